"""The daemon against real MAVLink peers: upload verified on a MAVSDK vehicle; release, restart
mid-route, abort and the command log on a scripted ArduPlane-like vehicle. Time is injected."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.daemon.lifecycle import State
from clotho_mission.daemon.service import Daemon, Refused
from clotho_mission.daemon.store import CommandLog
from clotho_mission.daemon.timekeeper import Telemetry
from clotho_mission.daemon.vehicle import MavlinkVehicle
from clotho_mission.mavlink.sim import SimulatedFleet
from clotho_mission.mavlink.sim_truth import DEFAULT_PARAMS, INTEGER_PARAMS
from daemon_support import TestClock, case1_plan, config
from sim.scripted_vehicle import Script, ScriptedVehicle

#: an hour after the test clock's start (1.8e9 s is 2027-01-15T08:00:00Z)
T0_ISO = "2027-01-15T09:00:00Z"


def make_daemon(tmp_path: Path, connection: str, sysid: int, clock: TestClock, **kw) -> Daemon:
    cfg = config(tmp_path, connection, sysid, release={"mode": "simultaneous"})
    vehicle = MavlinkVehicle(cfg, CommandLog(cfg.log), clock, stream_wait_s=0.2)
    return Daemon(cfg, vehicle, clock, **kw)


def test_a_posted_plan_is_uploaded_and_verified_on_a_simulated_vehicle(tmp_path: Path):
    clock = TestClock()
    home = case1_plan()["vehicles"][0]["mission"]["home"]
    with SimulatedFleet.start(
        sysids=[61], homes={61: [home["lat"], home["lon"], home["alt"]]}
    ) as sim:
        (simulated,) = sim.vehicles
        daemon = make_daemon(tmp_path, simulated.connection, 61, clock)
        plan = case1_plan()
        daemon.post_plan(plan, "POST /plan")
        assert daemon.step().state is State.UPLOADED
        stored = simulated.stored_mission()
        daemon.vehicle.close()
    expected = daemon.plan.mission.items
    assert len(stored) == len(expected) == len(plan["vehicles"][0]["mission"]["items"])
    assert all(a.same_as(b) for a, b in zip(stored, expected))  # what MAVSDK holds is the plan
    (entry,) = CommandLog(daemon.config.log).entries()
    assert entry["command"] == "MISSION_UPLOAD" and entry["verified"] is True
    assert entry["items"] == len(expected) and entry["vehicle"] == "uav1"


class OneSpeed:
    """A stand-in time keeper: asks for 16 m/s once, remembers what it was given."""

    def __init__(self, plan, t0):
        self.t0 = t0
        self.seen: list[tuple[Telemetry, float]] = []

    def initial(self):
        return 0

    def step(self, state, telemetry, t_s):
        self.seen.append((telemetry, t_s))
        return state + 1, (16.0 if state == 0 else None)


def scripted(clock: TestClock, offset_s: float = 0.0) -> ScriptedVehicle:
    """An ArduPlane-like peer at case 1's home with SITL's parameters."""
    home = case1_plan()["vehicles"][0]["mission"]["home"]
    script = Script(
        home=(round(home["lat"] * 1e7), round(home["lon"] * 1e7), home["alt"]),
        params=dict(DEFAULT_PARAMS),
        integer_params=INTEGER_PARAMS,
        heartbeat=True,
        answer_request_message=True,
        set_current_result=mavlink.MAV_RESULT_ACCEPTED,
        system_time_us=lambda: int((clock.time() + offset_s) * 1e6),
        ack_commands=(mavlink.MAV_CMD_DO_CHANGE_SPEED,),
    )
    return ScriptedVehicle(script, sysid=7)


def test_release_restart_mid_route_resume_and_abort_with_every_command_logged(tmp_path: Path):
    clock = TestClock()
    keepers: list[OneSpeed] = []

    def factory(plan, t0):
        keepers.append(OneSpeed(plan, t0))
        return keepers[-1]

    with scripted(clock) as vehicle:
        daemon = make_daemon(tmp_path, vehicle.connection, 7, clock, keeper_factory=factory)
        daemon.post_plan(case1_plan(), "inbox/plan.json")
        assert daemon.step().state is State.UPLOADED
        t0 = clock.time() + 3600.0
        daemon.start(T0_ISO)
        assert daemon.status.state is State.WAITING_T0
        assert daemon.step().state is State.WAITING_T0  # an hour ahead: nothing sent yet
        assert vehicle.current_seq == 0
        clock.advance(3300.0)
        status = daemon.step()  # the release window: waits on the clock for T0, then releases
        assert status.state is State.RELEASED, status
        assert vehicle.current_seq == 3 and clock.time() >= t0
        vehicle.current_seq = 6  # the aircraft flies its route
        clock.advance(30.0)
        status = daemon.step()
        assert status.state is State.KEEPING_TIME and status.current_seq == 6
        assert vehicle.events.commands == [(mavlink.MAV_CMD_DO_CHANGE_SPEED, [0.0, 16.0, -1.0])]
        assert keepers[0].t0 == t0 and keepers[0].seen[0][1] == pytest.approx(30.0, abs=0.5)

        # the daemon is killed: only the state file and the plan survive; the vehicle flies on
        daemon.vehicle.close()
        del daemon
        vehicle.current_seq = 7
        again = make_daemon(tmp_path, vehicle.connection, 7, clock, keeper_factory=factory)
        resumed = again.resume()
        assert resumed.state is State.KEEPING_TIME and resumed.current_seq == 7
        assert resumed.t0_utc_s == t0 and again.plan is not None
        assert mavlink.MAVLINK_MSG_ID_MISSION_CURRENT in vehicle.events.requests_for
        with pytest.raises(Refused, match="POST /abort first"):
            again.post_plan(case1_plan(), "POST /plan")

        again.abort()
        assert again.status.state is State.ABORTED and not again.status.abort_pending
        assert vehicle.current_seq == again.plan.end_seq == 8  # sent to its end loiter
        again.vehicle.close()
    log = CommandLog(again.config.log).entries()
    acting = [
        (e["command"], e.get("purpose"), e.get("seq"))
        for e in log
        if e["command"] != "REQUEST_MESSAGE"
    ]
    assert acting == [
        ("MISSION_UPLOAD", None, None),
        ("DO_SET_MISSION_CURRENT", "release", 3),
        ("DO_CHANGE_SPEED", None, None),
        ("DO_SET_MISSION_CURRENT", "abort", 8),
    ]
    assert all(e["vehicle"] == "uav1" and e["t_utc"].endswith("+00:00") for e in log)
    release = log[[e["command"] for e in log].index("DO_SET_MISSION_CURRENT")]
    assert release["acknowledged"] is True and release["sent_at_utc_s"] >= t0


@pytest.mark.parametrize(
    ("offset_s", "match"), [(2.0, r"host clock is -2\.000 s from"), (None, "no GPS time")]
)
def test_start_is_refused_when_gps_time_and_host_clock_disagree(tmp_path: Path, offset_s, match):
    clock = TestClock()
    with scripted(clock, offset_s or 0.0) as vehicle:
        if offset_s is None:
            vehicle.script.system_time_us = lambda: 0  # no GPS fix yet
        daemon = make_daemon(tmp_path, vehicle.connection, 7, clock)
        daemon.post_plan(case1_plan(), "POST /plan")
        daemon.step()
        with pytest.raises(Refused, match=match):
            daemon.start(T0_ISO)
        assert daemon.status.state is State.UPLOADED
        daemon.vehicle.close()


def test_the_daemon_command_serves_uploads_and_stops_on_sigterm(tmp_path: Path):
    """The whole face: `clotho-mission daemon` as its own process, a MAVSDK vehicle, the API."""
    import json
    import os
    import select
    import signal
    import socket
    import subprocess
    import sys
    import time

    from daemon_support import write_config
    from test_daemon_api import request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    home = case1_plan()["vehicles"][0]["mission"]["home"]
    with SimulatedFleet.start(
        sysids=[62], homes={62: [home["lat"], home["lon"], home["alt"]]}
    ) as sim:
        (simulated,) = sim.vehicles
        path = write_config(
            tmp_path,
            simulated.connection,
            62,
            api={"port": port, "token_file": "token"},
            time_keeping={"enabled": True, "period_s": 0.1},
        )
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
        proc = subprocess.Popen(
            [sys.executable, "-m", "clotho_mission", "daemon", "--config", str(path)],
            env=env,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines: list[str] = []

        def wait_for(text: str) -> None:
            """Read the daemon's log until ``text`` (select on its stderr: no sleeping)."""
            deadline = time.monotonic() + 60.0
            while not any(text in line for line in lines):
                left = deadline - time.monotonic()
                ready, _, _ = select.select([proc.stderr], [], [], max(left, 0))
                assert ready and left > 0, f"no {text!r} in {lines}"
                line = proc.stderr.readline()
                assert line, f"the daemon exited: {lines}"
                lines.append(line)

        try:
            wait_for("API listening on 127.0.0.1:")
            code, answer = request(("127.0.0.1", port), "POST", "/plan", case1_plan())
            assert code == 202, answer
            wait_for("plan_received -> uploaded")
            _, answer = request(("127.0.0.1", port), "GET", "/status")
            assert answer["state"] == "uploaded", answer
            sent = case1_plan()["vehicles"][0]["mission"]["items"]
            assert len(simulated.stored_mission()) == len(sent) == 9  # every item, no more
        finally:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, lines + [err]
    saved = json.loads((tmp_path / "state" / "state.json").read_text())
    assert saved["status"]["state"] == "uploaded"


def test_link_loss_in_flight_keeps_the_state_and_resumes(tmp_path: Path):
    clock = TestClock()
    with scripted(clock) as vehicle:
        daemon = make_daemon(tmp_path, vehicle.connection, 7, clock)
        daemon.post_plan(case1_plan(), "POST /plan")
        daemon.step()
        daemon.start(T0_ISO)
        clock.advance(3300.0)
        assert daemon.step().state is State.RELEASED
        vehicle.current_seq = 5
        assert daemon.step().state is State.KEEPING_TIME
        vehicle._silent = True  # the radio link goes quiet
        status = daemon.step()
        assert status.state is State.KEEPING_TIME and not status.link_up
        vehicle._silent = False
        vehicle.current_seq = 7
        status = daemon.step()
        assert status.link_up and status.current_seq == 7
        daemon.vehicle.close()
    sent = [e["command"] for e in CommandLog(daemon.config.log).entries()]
    assert sent.count("DO_SET_MISSION_CURRENT") == 1  # the release only: nothing re-sent


def test_a_t0_that_passed_while_the_daemon_was_down_is_refused_not_flown_late(tmp_path: Path):
    clock = TestClock()
    with scripted(clock) as vehicle:
        daemon = make_daemon(tmp_path, vehicle.connection, 7, clock)
        daemon.post_plan(case1_plan(), "POST /plan")
        daemon.step()
        daemon.start(T0_ISO)
        daemon.vehicle.close()
        clock.advance(7200.0)  # down for two hours, past T0
        again = make_daemon(tmp_path, vehicle.connection, 7, clock)
        assert again.resume().state is State.WAITING_T0
        status = again.step()
        assert status.state is State.RELEASE_FAILED and "T0 passed" in (status.reason or "")
        assert vehicle.current_seq == 0  # still in its hold
        again.vehicle.close()
    sent = [e["command"] for e in CommandLog(again.config.log).entries()]
    assert "DO_SET_MISSION_CURRENT" not in sent


@pytest.mark.parametrize(
    ("request_", "expected"), [("abort", State.UPLOADED), ("stop", State.WAITING_T0)]
)
def test_an_abort_or_a_stop_while_the_release_waits_for_t0_sends_nothing(
    tmp_path: Path, request_, expected
):
    class AbortingClock(TestClock):
        """Calls ``hook`` on the first sleep: an abort arriving while the release waits."""

        hook = None

        def sleep(self, seconds: float) -> None:
            hook, self.hook = self.hook, None
            if hook is not None:
                hook()
            super().sleep(seconds)

    clock = AbortingClock()
    with scripted(clock) as vehicle:
        daemon = make_daemon(tmp_path, vehicle.connection, 7, clock)
        daemon.post_plan(case1_plan(), "POST /plan")
        daemon.step()
        daemon.start(T0_ISO)
        clock.advance(3300.0)
        clock.hook = getattr(daemon, request_)
        status = daemon.step()
        assert status.state is expected  # a stop (SIGTERM) keeps the start for the restart
        assert daemon.store.load().state is expected
        if request_ == "abort":
            assert "cancelled" in (status.reason or "")
        assert vehicle.current_seq == 0  # never released
        daemon.vehicle.close()
    sent = [e["command"] for e in CommandLog(daemon.config.log).entries()]
    assert "DO_SET_MISSION_CURRENT" not in sent


class CirclingHold:
    """GLOBAL_POSITION_INT of an aircraft circling case 1's hold clockwise (the scripted vehicle
    publishes no position): a function of the injected wall clock."""

    def __init__(self, plan: dict, clock: TestClock, speed_ms: float = 17.87):
        import math

        from clotho_mission.geo.frame import EnuFrame
        from clotho_mission.scenario.model import Origin

        items = plan["vehicles"][0]["mission"]["items"]
        hold = next(it for it in items if it["command"] == mavlink.MAV_CMD_NAV_LOITER_UNLIM)
        self.frame = EnuFrame(Origin(hold["params"][4], hold["params"][5], 0.0))
        self.radius_m = abs(hold["params"][2])
        self.speed_ms = speed_ms
        self.start_s = clock.time()
        self.math = math

    def __call__(self, link, sysid, compid, clock):
        from clotho_mission.fleet.release import Observation

        m = self.math
        phase = 1.0 - self.speed_ms / self.radius_m * (clock.time() - self.start_s)
        e, n = self.radius_m * m.cos(phase), self.radius_m * m.sin(phase)
        course = phase - m.pi / 2  # clockwise
        lat, lon, _ = self.frame.to_geodetic(e, n)
        vn, ve = self.speed_ms * m.sin(course), self.speed_ms * m.cos(course)
        return Observation(clock.time(), float(lat), float(lon), vn, ve)


def test_the_default_timed_release_aims_the_passage_of_a_at_t0(tmp_path: Path):
    clock = TestClock()
    plan = case1_plan()
    with scripted(clock) as vehicle:
        cfg = config(tmp_path, vehicle.connection, 7)  # release: timed (the default)
        port = MavlinkVehicle(
            cfg,
            CommandLog(cfg.log),
            clock,
            position_source=CirclingHold(plan, clock),
            stream_wait_s=0.2,
        )
        daemon = Daemon(cfg, port, clock)
        daemon.post_plan(plan, "POST /plan")
        daemon.step()
        daemon.start(T0_ISO)
        t0 = clock.time() + 3600.0
        clock.advance(3000.0)
        status = daemon.step()
        assert status.state is State.RELEASED, status
        assert vehicle.current_seq == 3
        port.close()
    (release,) = [e for e in CommandLog(cfg.log).entries() if e.get("purpose") == "release"]
    assert release["mode"] == "timed" and release["acknowledged"] is True
    assert release["predicted_a_utc_s"] == pytest.approx(t0, abs=1e-6)
    # sent before T0, by the run-in from the hold to A (at most one loiter turn and the way in)
    assert t0 - 400.0 < release["sent_at_utc_s"] < t0
