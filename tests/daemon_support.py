"""Shared by the daemon tests: a real fleet plan (paper case 1), a daemon.yaml, a test clock."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from clotho_mission.daemon.config import DaemonConfig, load_daemon_config
from test_fleet_start import WallClock

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
TOKEN = "0123456789abcdef0123456789abcdef"
_PLAN: dict = {}


def case1_plan() -> dict:
    """The fleet plan of paper case 1 (one aircraft: hold, route, end loiter), planned once."""
    if not _PLAN:
        from clotho_mission.formats.fleet_plan import fleet_plan_to_dict
        from clotho_mission.pipeline import run_pipeline
        from clotho_mission.scenario.loader import load_scenario

        run = run_pipeline(load_scenario(MISSIONS / "paper_case1.yaml"))
        assert run.ok
        _PLAN.update(json.loads(json.dumps(fleet_plan_to_dict(run.plan))))
    return json.loads(json.dumps(_PLAN))


def write_config(folder: Path, connection: str, sysid: int, **extra) -> Path:
    (folder / "token").write_text(TOKEN + "\n")
    doc = {
        "vehicle": {
            "id": "uav1",
            "connection": connection,
            "sysid": sysid,
            "timeout_s": 0.5,
            "retries": 3,
        },
        "inbox": "inbox",
        "state": "state/state.json",
        "api": {"port": 8765, "token_file": "token"},
        "log": "log/commands.jsonl",
    }
    doc.update(extra)
    path = folder / "daemon.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def config(
    folder: Path, connection: str = "udpout:127.0.0.1:9", sysid: int = 1, **extra
) -> DaemonConfig:
    return load_daemon_config(write_config(folder, connection, sysid, **extra))


class TestClock(WallClock):
    """test_fleet_start's wall clock for the daemon's tests: real monotonic time, a wall clock
    that moves only when slept on or advanced (waiting an hour for T0 returns at once); a
    negative sleep does not turn it back."""

    __test__ = False

    def __init__(self, wall_s: float = 1_800_000_000.0) -> None:
        super().__init__(wall_s)

    def sleep(self, seconds: float) -> None:
        super().sleep(max(seconds, 0.0))

    advance = sleep
