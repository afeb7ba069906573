"""Shared by the daemon tests: a real fleet plan (paper case 1), a daemon.yaml, a test clock."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import yaml

from clotho_mission.daemon.config import DaemonConfig, load_daemon_config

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


class TestClock:
    """Real monotonic time (links and protocol timeouts run on it), a wall clock that moves only
    when slept on or advanced: waiting an hour for T0 returns at once."""

    __test__ = False

    def __init__(self, wall_s: float = 1_800_000_000.0) -> None:
        self._wall = wall_s
        self._lock = threading.Lock()
        self.slept = 0.0

    def monotonic(self) -> float:
        return time.monotonic()

    def time(self) -> float:
        with self._lock:
            return self._wall

    def sleep(self, seconds: float) -> None:
        with self._lock:
            self._wall += max(seconds, 0.0)
            self.slept += max(seconds, 0.0)

    advance = sleep
