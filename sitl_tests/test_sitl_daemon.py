"""The companion-computer daemon beside ArduPlane SITL, killed and restarted mid-route (issue 9).

`clotho-mission daemon --config daemon.yaml` runs as its own process on SERIAL1 of one SITL
instance (the role of TELEM2 beside a real autopilot), as a user deploys it: the fleet plan of the
paper's case 1 (one aircraft; a takeoff added) is POSTed to its API, it uploads and verifies the
mission, the harness arms the aircraft in AUTO (the daemon never arms), and once the aircraft
circles its hold the test POSTs a T0 (vehicle GPS time, ``clock.time_scale`` = the SITL speedup).
The daemon releases it on its own, keeps time, and halfway along the route it is killed (SIGKILL:
no goodbye, only its state file is left) and, 10 sim seconds later, started again.

Issue 9's goal: it resumes (reads the vehicle's current item, keeps time again, never releases
twice) and the aircraft still passes B within 1 s of the schedule (T0 + the planned A->B time).
Measured on the flown track (SERIAL2 at 10 Hz, the fleet-flight harness), not on what the daemon
believes. T0 is mapped to the harness's wall clock by SYSTEM_TIME samples (GPS time, wall time
of reception) taken on the control link throughout.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20.common import MAVLINK_MSG_ID_SYSTEM_TIME

import test_sitl_fleet_flight as flight
from clotho_mission.errors import LinkError
from clotho_mission.formats.fleet_plan import fleet_plan_to_dict
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from sitl_harness import SitlInstance, speedup
from test_sitl_keep_time import WIND_UNIFORM, _set_param, range_allows

GOAL_S = 1.0
TOKEN = "sitl-daemon-test-token-0123456789abcdef"
SRC = str(Path(__file__).resolve().parents[1] / "src")
ENV = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))


class _Daemon:
    """The daemon as its own process, its log (stderr) read line by line."""

    def __init__(self, config: Path) -> None:
        cmd = [sys.executable, "-m", "clotho_mission", "daemon", "--config", str(config)]
        self.proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []

    def wait_for(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        assert self.proc.stderr is not None
        while not any(text in line for line in self.lines):
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self.proc.stderr], [], [], max(left, 0.0))
            if not (ready and left > 0):
                raise AssertionError(f"no {text!r} from the daemon in {timeout_s} s: {self.lines}")
            line = self.proc.stderr.readline()
            assert line, f"the daemon exited: {self.lines}"
            self.lines.append(line)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill()


def _request(port: int, method: str, path: str, body: Any = None) -> tuple[int, Any]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method)
    req.add_header("Authorization", f"Bearer {TOKEN}")
    try:
        with urllib.request.urlopen(req, timeout=20) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def _utc_iso(seconds: float) -> str:
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat().replace("+00:00", "Z")


class _GpsClock:
    """SYSTEM_TIME on the control link, sampled in a thread: (GPS UTC s, wall s) pairs, so that
    vehicle instants (T0, the logged release) map to the harness's wall clock and back."""

    def __init__(self, instance: SitlInstance) -> None:
        self.instance = instance
        self.samples: list[tuple[float, float]] = []
        self._stop = threading.Event()
        instance.set_message_interval(MAVLINK_MSG_ID_SYSTEM_TIME, 10.0)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        link = self.instance.control
        assert link is not None
        while not self._stop.is_set():
            try:
                msg = link.recv(("SYSTEM_TIME",), source_system=self.instance.sysid,
                            source_component=1, timeout_s=0.5)  # fmt: skip
            except LinkError:  # the harness closed the link: the flight is over
                return
            if msg is not None and msg.time_unix_usec > 0:
                self.samples.append((msg.time_unix_usec * 1e-6, time.time()))

    def now_gps(self, timeout_s: float = 20.0) -> float:
        deadline = time.monotonic() + timeout_s
        while not self.samples:
            assert time.monotonic() < deadline, "no SYSTEM_TIME with GPS time from SITL"
            time.sleep(0.05)
        return self.samples[-1][0]

    def wait_gps(self, gps_s: float, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while self.now_gps() < gps_s:
            assert time.monotonic() < deadline, f"SITL's GPS time did not reach {gps_s}"
            time.sleep(0.05)

    def wall_of(self, gps_s: float) -> float:
        gps, wall = np.array(self.samples).T
        return float(np.interp(gps_s, gps, wall))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("wind_ms", "from_deg"),
    [
        # met (speedup 3, 2026-12-18, session 13): A +0.65 s, B +0.20 s
        pytest.param(0.0, 0.0, id="still"),
        # the wind in the scenario and in SITL (SIM_WIND_T 1: the same at every height); the
        # daemon releases in its vehicle's own WIND estimate and keeps time in it. Met (speedup
        # 3, 2026-12-18, session 14, 52d6840): resumed keeping time, A +0.30 s, B +0.25 s
        pytest.param(10.0, 0.0, id="10ms_from0_given"),
    ],
)
def test_daemon_killed_mid_route_resumes_and_arrives_on_time(
    arduplane: Path, tmp_path: Path, wind_ms: float, from_deg: float
) -> None:
    source = flight.MISSIONS / "paper_case1.yaml"
    raw = yaml.safe_load(source.read_text(encoding="utf-8"))
    raw.setdefault("mission", {})["takeoff"] = flight.TAKEOFF
    if wind_ms > 0:
        raw["wind"] = {"speed": wind_ms, "from_deg": from_deg}
    scenario_file = tmp_path / source.name
    scenario_file.write_text(yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    plan = plan_scenario(load_scenario(scenario_file))  # the plan fly_fleet flies (deterministic)
    (vehicle,) = plan.vehicles
    assert vehicle.trajectory is not None
    arrival_s = float(vehicle.trajectory.arrival_s)
    document = json.loads(json.dumps(fleet_plan_to_dict(plan)))

    port = _free_port()
    (tmp_path / "token").write_text(TOKEN + "\n", encoding="utf-8")
    os.chmod(tmp_path / "token", 0o600)
    state: dict[str, Any] = {}

    def prepare(fleet: list[SitlInstance]) -> None:
        (instance,) = fleet
        if wind_ms > 0:  # the whole flight in the wind, the hold included
            _set_param(instance, "SIM_WIND_DIR", from_deg)
            _set_param(instance, "SIM_WIND_SPD", wind_ms)
            _set_param(instance, "SIM_WIND_T", WIND_UNIFORM)
        config = {
            "vehicle": {
                "id": vehicle.id,
                "connection": instance.connection(1),
                "sysid": instance.sysid,
            },  # fmt: skip
            "inbox": "inbox",
            "state": "state/state.json",
            "api": {"port": port, "token_file": "token"},
            "log": "log/commands.jsonl",
            "time_keeping": {"enabled": True, "period_s": 1.0},
            "clock": {"time_scale": speedup()},
        }
        path = tmp_path / "daemon.yaml"
        path.write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
        daemon = _Daemon(path)
        state.update(config=path, daemon=daemon, gps=_GpsClock(instance))
        daemon.wait_for("API listening on 127.0.0.1:", 60.0)
        code, answer = _request(port, "POST", "/plan", document)
        assert code == 202, answer
        daemon.wait_for("uploaded", 120.0)

    def release(_config: Any, _missions: Any, _fleet_file: Path) -> Any:
        gps: _GpsClock = state["gps"]
        daemon: _Daemon = state["daemon"]
        t0 = gps.now_gps() + 240.0  # vehicle seconds: time to predict and to fly to A
        code, answer = _request(port, "POST", "/start", {"t0_utc": _utc_iso(t0)})
        assert code == 200, answer
        daemon.wait_for("keeping_time", 240.0 / speedup() + 180.0)
        gps.wait_gps(t0 + 0.5 * arrival_s, timeout_s=arrival_s / speedup() + 120.0)
        daemon.kill()  # mid-route
        killed_gps = gps.now_gps()
        gps.wait_gps(killed_gps + 10.0, timeout_s=60.0)  # the aircraft flies on alone
        state["restart_gps"] = gps.now_gps()
        daemon = state["daemon"] = _Daemon(state["config"])
        daemon.wait_for("API listening on 127.0.0.1:", 60.0)
        state["resumed"] = _request(port, "GET", "/status")[1]
        log = [
            json.loads(x) for x in (tmp_path / "log" / "commands.jsonl").read_text().splitlines()
        ]
        (rel,) = [e for e in log if e["command"] == "DO_SET_MISSION_CURRENT"]
        released_wall = gps.wall_of(float(rel["sent_at_utc_s"]))
        return {vehicle.id: released_wall}, gps.wall_of(t0), {"t0_utc_s": t0}

    try:
        _, report = flight.fly_fleet(arduplane, tmp_path, scenario_file, release, prepare)
        state["status"] = _request(port, "GET", "/status")[1]
    finally:
        if "daemon" in state:
            state["daemon"].stop()
        if "gps" in state:
            state["gps"].stop()
    report.update(
        case="paper_case1",
        release="daemon, killed mid-route and restarted"
        + (f", wind {wind_ms:g} m/s from {from_deg:g} given" if wind_ms > 0 else ""),
    )
    report["range_allows"] = range_allows(plan, wind_ms, from_deg)
    m = report["vehicles"][vehicle.id]
    m["B_vs_schedule_s"] = m["A_passage_common_s"] + m["arrival_error_s"]
    target = os.environ.get("ARDUPILOT_SITL_REPORT")
    if target:
        Path(target).mkdir(parents=True, exist_ok=True)
        (Path(target) / f"flight_daemon_restart_{wind_ms:g}_{from_deg:g}.json").write_text(
            json.dumps(report, indent=2)
        )
    print(f"\nSITL daemon flight (speedup x{speedup()}): A->B {m['A_to_B_flown_s']:.2f} s flown vs "
          f"{m['A_to_B_planned_s']:.2f} s planned, cross-track max {m['cross_track_m']['max']:.1f} "
          f"m, sim rate x{m['sim_rate_release_to_A']:.2f}")  # fmt: skip
    print(f"  {vehicle.id}: A {m['A_passage_common_s']:+.2f} s and B {m['B_vs_schedule_s']:+.2f} s "
          f"against the schedule; resumed as {state['resumed'].get('state')}")  # fmt: skip

    log = [json.loads(x) for x in (tmp_path / "log" / "commands.jsonl").read_text().splitlines()]
    releases = [e for e in log if e["command"] == "DO_SET_MISSION_CURRENT"]
    assert len(releases) == 1 and releases[0]["acknowledged"], releases  # never released twice
    assert state["resumed"]["state"] == "keeping_time", state["resumed"]
    after = [e for e in log if e["command"] == "DO_CHANGE_SPEED"
             and e["t_utc_s"] > state["restart_gps"]]  # fmt: skip
    assert any(e["result"] == "ACCEPTED" for e in after), after
    assert abs(m["sim_rate_release_to_A"] / speedup() - 1.0) <= 0.05, m["sim_rate_release_to_A"]
    assert m["pass_A_m"] < 40.0 and m["pass_B_m"] < 40.0, m
    assert m["cross_track_m"]["max"] <= flight.PATH_GOAL_M, m["cross_track_m"]
    print(f"  the airspeed range allows the plan in this wind: {report['range_allows']}")
    if report["range_allows"]:  # issue 9: within 1 s wherever the airspeed range allows it
        assert abs(m["B_vs_schedule_s"]) <= GOAL_S, m
