"""The whole chain flown with no autopilot binary (issue 9, items 4 and 6): paper case 3 planned,
uploaded to flying simulated ArduPlanes on loopback, released on time and kept on schedule in a
wind the scenario does not know; and the companion-computer daemon killed and restarted mid-route.

Every figure is measured on the simulated truth (the vehicles' own positions every tick), not on
what the ground side believes. The bounds are issue 9's goals (A passages within 1 s, arrival
within 1 s of the plan, every pair at least R_safe apart over the whole flight); a goal the
flight misses is marked expected-to-fail naming the issue. The simulation runs
``CLOTHO_SIM_SPEEDUP`` (default 10, as the SITL runs) times faster than the wall clock; the
ground side keeps time at the same factor (``--time-scale``, the daemon's ``clock.time_scale``).
The timed release predicts for a horizon of two loiter turns (about 23 s of wall time at x10)
and must finish predicting within it: on a machine too busy for that (seen at a load of 15 on 2
cores, where one prediction took 28-41 s) the release is refused; lower the speed-up there
(``CLOTHO_SIM_SPEEDUP=2.5``).
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import pytest

from clotho_mission.formats.fleet_plan import fleet_plan_from_dict, write_fleet_plan
from clotho_mission.mavlink.sim_autopilot import SimVehicleSpec
from clotho_mission.mavlink.sim_flight import FlyingFleetProcess
from clotho_mission.mission.items import Home
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import WindBand
from clotho_mission.sim.flown import Pose, flown_figures
from clotho_mission.sim.wind import Wind

ROOT = Path(__file__).resolve().parents[1]
SPEEDUP = float(os.environ.get("CLOTHO_SIM_SPEEDUP", "10"))
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), PYTHONFAULTHANDLER="1")
R_SAFE_M = 20.0
GOAL_S = 1.0


@pytest.fixture(scope="module")
def case3_flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """`clotho-mission simulate` on paper case 3, keeping time in 6 m/s from 270 deg (the
    scenario has no wind), as its own process: its JSON and exit status."""
    out = tmp_path_factory.mktemp("case3")
    run = run_pipeline(load_scenario(ROOT / "missions" / "paper_case3.yaml"))
    assert run.ok
    write_fleet_plan(out / "fleet_plan.json", run.plan)
    cmd = [sys.executable, "-m", "clotho_mission", "simulate", str(out), "--keep-time",
           "--wind-speed", "6", "--wind-from", "270", "--speedup", str(SPEEDUP), "--json",
           "--track", str(out / "track.json")]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=900)
    assert done.stdout.strip(), done.stderr[-3000:]
    result = json.loads(done.stdout)
    result["returncode"], result["stderr"] = done.returncode, done.stderr
    result["plan"] = run.plan
    result["track"] = json.loads((out / "track.json").read_text(encoding="utf-8"))
    return result


def test_the_chain_uploads_releases_keeps_time_and_every_aircraft_arrives(case3_flight):
    """Upload verified (the vehicles' parameters and homes judged first), the timed release
    acknowledged, airspeed commands acknowledged, and all three at B (the simulated truth)."""
    assert case3_flight["returncode"] == 0, case3_flight["stderr"][-3000:]
    flown = case3_flight["flown"]
    assert all(math.isfinite(e) for e in flown["arrival_error_s"]), flown
    assert sum(r["commands"] for r in case3_flight["keep_time"]) > 0, case3_flight["keep_time"]
    # the release's rows (start's own), one per vehicle, each timed on the common T0
    rows = case3_flight["release"]
    assert [r["id"] for r in rows] == [v.id for v in case3_flight["plan"].vehicles], rows
    assert all(r["acknowledged"] and r["sensitivity"] is not None for r in rows), rows
    assert len({r["predicted_a_utc_s"] for r in rows}) == 1, rows


def test_the_keeper_keeps_every_aircraft_until_b(case3_flight):
    """Every aircraft located from its mission item and commanded until B (uav3, 500 m ahead at
    A, was never located by the 400 m cold window before)."""
    rows = case3_flight["keep_time"]
    assert all(r["commands"] > 0 and r["state"] == "passed B" for r in rows), rows


# the run-in kept from its line on (control.runin): 0.08 s (x5) / 0.27 s (x10) apart, was 0.89 /
# 1.07 s flown open-loop from the release
def test_the_fleet_passes_its_start_points_within_a_second(case3_flight):
    assert case3_flight["flown"]["a_spread_s"] <= GOAL_S, case3_flight["flown"]


@pytest.mark.xfail(strict=True, reason="issue 9: in the 6 m/s tailwind the plan (no wind known) "
                   "needs airspeeds below AIRSPEED_MIN 10 m/s: uav3 is held at 10, the shared clock "
                   "hastens (rate up to 1.43) and the fleet passes B 8.8-10.8 s early together "
                   "(spread 0.1-0.6 s)")  # fmt: skip
def test_every_aircraft_arrives_within_a_second_of_the_plan(case3_flight):
    errors = case3_flight["flown"]["arrival_error_s"]
    assert max(abs(e) for e in errors) <= GOAL_S, errors


def test_the_written_track_puts_each_aircraft_at_a_and_b_when_the_table_says(case3_flight):
    """`--track`'s file (1 Hz, t from T0, the plan's ENU frame): at the A passage and the arrival
    the flown table reports, each aircraft is within one second of flight of its start and
    goal points (so the file lines up with the figures and with sitl_tests' tracks)."""
    plan, track, flown = case3_flight["plan"], case3_flight["track"], case3_flight["flown"]
    assert track["format"] == "clotho-mission/simulated-track"
    for k, v in enumerate(plan.vehicles):
        rows = track["vehicles"][v.id]
        t = [r[0] for r in rows]
        assert all(b - a == pytest.approx(1.0, abs=0.11) for a, b in zip(t[1:], t[2:])), v.id
        for when, pose in (
            (flown["a_error_s"][k], v.path.start_pose),
            (v.trajectory.arrival_s + flown["arrival_error_s"][k], v.path.end_pose),
        ):
            near = min(rows, key=lambda r: abs(r[0] - when))
            off = math.hypot(near[1] - pose[0], near[2] - pose[1])
            assert off <= 25.0 * (abs(near[0] - when) + 0.1) + 5.0, (v.id, when, near, pose)


def test_every_pair_keeps_the_safety_distance_over_the_whole_flight(case3_flight):
    closest = case3_flight["flown"]["closest"]
    assert closest["m"] >= R_SAFE_M, closest


# ---- the daemon ---------------------------------------------------------------------------------


def _utc_iso(seconds: float) -> str:
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat().replace("+00:00", "Z")


class _Daemon:
    """`clotho-mission daemon` as its own process, its log read line by line (select, no sleep)."""

    def __init__(self, config: Path) -> None:
        cmd = [sys.executable, "-m", "clotho_mission", "daemon", "--config", str(config)]
        self.proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []

    def wait_for(self, text: str, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        assert self.proc.stderr is not None
        while not any(text in line for line in self.lines):
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self.proc.stderr], [], [], max(left, 0))
            if not (ready and left > 0):  # stuck: its threads' stacks (PYTHONFAULTHANDLER)
                self.proc.send_signal(signal.SIGABRT)
                _, err = self.proc.communicate(timeout=30)
                raise AssertionError(f"no {text!r} in {self.lines}\n{err}")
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


@pytest.fixture(scope="module")
def daemon_flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Paper case 1's aircraft with its daemon: plan posted, verified upload, timed release at
    T0 (vehicle GPS time), keeping time in 6 m/s from 270 deg; the daemon is killed (SIGKILL)
    halfway along the route and started again. Its statuses, command log and flown figures."""
    from daemon_support import case1_plan, write_config
    from test_daemon_api import request

    tmp_path = tmp_path_factory.mktemp("daemon")

    document = case1_plan()
    plan = fleet_plan_from_dict(document)
    (v,) = plan.vehicles
    home = document["vehicles"][0]["mission"]["home"]
    spec = SimVehicleSpec(5, Home(home["lat"], home["lon"], home["alt"]), 200.0)
    wind = Wind((WindBand(6.0, 270.0),))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    api = ("127.0.0.1", port)
    with FlyingFleetProcess([spec], plan.frame, wind, speedup=SPEEDUP) as fleet:
        config = write_config(
            tmp_path, fleet.vehicles[0].connection, 5,
            api={"port": port, "token_file": "token"},
            time_keeping={"enabled": True, "period_s": 1.0},
            clock={"time_scale": SPEEDUP},
        )  # fmt: skip
        daemon = _Daemon(config)
        try:
            daemon.wait_for("API listening on 127.0.0.1:")
            code, answer = request(api, "POST", "/plan", document)
            assert code == 202, answer
            daemon.wait_for("-> uploaded")
            uploaded_s = fleet.now_s()
            t0 = fleet.gps_utc_s() + 300.0  # vehicle seconds: time to predict and to fly to A
            code, answer = request(api, "POST", "/start", {"t0_utc": _utc_iso(t0)})
            assert code == 200, answer
            daemon.wait_for("-> keeping_time", timeout_s=600.0 / SPEEDUP + 120.0)
            arrival = float(v.trajectory.arrival_s)  # type: ignore[union-attr]
            t0_s = t0 - fleet.epoch_utc_s  # vehicle time of T0
            fleet.wait_for(t0_s + 0.5 * arrival)
            daemon.kill()  # mid-route: no goodbye, the state file is all that is left
            fleet.wait_for(fleet.now_s() + 10.0)  # the aircraft flies on for 10 s alone
            restart_gps = fleet.gps_utc_s()
            daemon = _Daemon(config)
            daemon.wait_for("API listening on 127.0.0.1:")
            _, resumed = request(api, "GET", "/status")
            fleet.wait_for(t0_s + arrival + 20.0)
            _, status = request(api, "GET", "/status")
            track = fleet.track()
        finally:
            daemon.stop()
    log = [json.loads(x) for x in (tmp_path / "log" / "commands.jsonl").read_text().splitlines()]
    figures = flown_figures(
        track, [v.id], [Pose(*v.path.start_pose)], [Pose(*v.path.end_pose)], [arrival], t0_s,
        uploaded_s,
    )  # fmt: skip
    return {"resumed": resumed, "status": status, "log": log, "restart_gps": restart_gps,
            "figures": figures}  # fmt: skip


def test_the_daemon_killed_mid_route_resumes_keeping_time_and_never_releases_twice(daemon_flight):
    """Restarted, it reads the vehicle's item and goes on keeping time (the state file and the
    vehicle are all it has), sends airspeed commands again, and the aircraft reaches B."""
    assert daemon_flight["resumed"]["state"] == "keeping_time", daemon_flight["resumed"]
    assert daemon_flight["status"]["state"] == "arrived", daemon_flight["status"]
    log = daemon_flight["log"]
    releases = [e for e in log if e["command"] == "DO_SET_MISSION_CURRENT"]
    assert len(releases) == 1 and releases[0]["acknowledged"], releases
    after = [e for e in log if e["command"] == "DO_CHANGE_SPEED"
             and e["t_utc_s"] > daemon_flight["restart_gps"]]  # fmt: skip
    assert any(e["result"] == "ACCEPTED" for e in after), after
    assert math.isfinite(daemon_flight["figures"].arrival_s[0])


def test_the_daemons_aircraft_arrives_within_a_second_after_the_restart(daemon_flight):
    """Issue 9's goal after a restart mid-route in 6 m/s from 270 deg. Met in 3 flights at x10 on
    an idle machine once the keeper located vehicles along the whole route (it missed by 1.3-1.9 s
    before, at x2.5 on a loaded one)."""
    figures = daemon_flight["figures"]
    assert abs(figures.arrival_error_s[0]) <= GOAL_S, figures
