"""The fleet clock shared between daemons over MAVLink (issue 9, item 3), flown with no autopilot
binary: paper case 3's three aircraft, each with its own daemon beside its own simulated
ArduPlane (the loopback sim forwards their V2_EXTENSION broadcasts as ArduPilot's routing and a
fleet radio would), in a 6 m/s wind from 45 deg the plan does not know (against the fleet's
north-east route), uav2 commandable only up to 19 m/s EAS: it cannot keep its schedule.

Two fleets fly side by side in one simulation, the same plan, the same wind: daemons 1-3 share
the clock (``time_keeping.shared_clock``), daemons 11-13 each keep the plan's own clock. The
goal (issue 9): with the shared clock the aircraft keep their relative timing, their passages
of B within 1 s of each other, while the arrival moves for all; alone uav2 falls behind. Every
figure is measured on the simulated truth. Speed-up ``CLOTHO_SIM_SPEEDUP`` (default 10).
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest

from clotho_mission.cli.daemon_cmd import anchor_on_vehicle
from clotho_mission.daemon.config import load_daemon_config
from clotho_mission.daemon.lifecycle import State
from clotho_mission.daemon.service import Daemon
from clotho_mission.daemon.store import CommandLog
from clotho_mission.daemon.vehicle import MavlinkVehicle
from clotho_mission.fleet.clock import VehicleClock
from clotho_mission.fleet.keeper import keeper_for
from clotho_mission.formats.fleet_plan import fleet_plan_from_dict, fleet_plan_to_dict
from clotho_mission.mavlink.sim_autopilot import SimVehicleSpec
from clotho_mission.mavlink.sim_flight import FlyingFleetProcess
from clotho_mission.mavlink.sim_truth import DEFAULT_PARAMS
from clotho_mission.mission.items import Home
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import WindBand
from clotho_mission.sim.flown import FlownTrack, Pose, flown_figures
from clotho_mission.sim.wind import Wind
from daemon_support import write_config
from test_sim_chain import ROOT, _utc_iso

#: six daemons share this process (one GIL): at x10 a step of theirs (0.1 s of wall time per
#: vehicle second) came late enough for peers to look silent; x5 by default
SPEEDUP = float(os.environ.get("CLOTHO_SIM_SPEEDUP", "5"))
#: vehicle seconds from the start to T0: time for six timed-release predictions and the run-in
T0_AHEAD_S = 600.0

SHARED, ALONE = (1, 2, 3), (11, 12, 13)
HOLD_PHASES_DEG = (0.0, 137.5, 275.0)  # as `simulate` spreads them
#: each vehicle's own range (EAS, the autopilot's convention: SITL's AIRSPEED_MIN/MAX, which
#: the simulated ArduPlane enforces); uav2's ceiling below what the headwind asks of it
RANGES = {
    v: (DEFAULT_PARAMS["AIRSPEED_MIN"], 19.0 if v == "uav2" else DEFAULT_PARAMS["AIRSPEED_MAX"])
    for v in ("uav1", "uav2", "uav3")
}
GOAL_S = 1.0


def _daemon(folder: Path, connection: str, sysid: int, vehicle_id: str, plan, shared: bool):
    folder.mkdir()
    keeping: dict = {"enabled": True, "period_s": 1.0}
    if shared:
        peers = [s for s in SHARED if s != sysid]
        keeping["shared_clock"] = {"enabled": True, "peers": peers, "timeout_s": 5.0}
    path = write_config(
        # six daemons' threads in one process read SYSTEM_TIME a little late (0.4 vehicle s at
        # x10 is 40 ms): the clock check's bound in vehicle seconds, widened for the sim only
        folder, connection, sysid, clock={"time_scale": SPEEDUP, "max_offset_s": 1.0},
        time_keeping=keeping,
        vehicle={"id": vehicle_id, "connection": connection, "sysid": sysid, "timeout_s": 0.5,
                 "retries": 3},
    )  # fmt: skip
    config = load_daemon_config(path)
    clock = VehicleClock(config.time_scale)
    vehicle = MavlinkVehicle(config, CommandLog(config.log), clock)
    anchor_on_vehicle(vehicle, clock, logging.getLogger("test"))

    def factory(vehicle_plan, _t0):
        return keeper_for(plan, vehicle_plan.id, RANGES.get(vehicle_plan.id, (None, None)))

    daemon = Daemon(config, vehicle, clock, keeper_factory=factory)
    daemon.resume()
    return daemon


def _wait(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def _columns(track: FlownTrack, sysids) -> FlownTrack:
    k = [track.sysids.index(s) for s in sysids]
    return FlownTrack(tuple(sysids), track.t_s, track.east_m[:, k], track.north_m[:, k],
                      track.up_m[:, k], track.item[:, k])  # fmt: skip


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("shared_clock")
    run = run_pipeline(load_scenario(ROOT / "missions" / "paper_case3.yaml"))
    assert run.ok
    document = json.loads(json.dumps(fleet_plan_to_dict(run.plan)))
    plan = fleet_plan_from_dict(document)
    ids = [v.id for v in plan.vehicles]
    specs = []
    for group in (SHARED, ALONE):
        for sysid, v, phase in zip(group, plan.vehicles, HOLD_PHASES_DEG, strict=True):
            h = v.mission.home  # type: ignore[union-attr]
            specs.append(SimVehicleSpec(sysid, Home(h.lat_deg, h.lon_deg, h.alt_m), phase))
    wind = Wind((WindBand(6.0, 45.0),))
    daemons: list[Daemon] = []
    threads: list[threading.Thread] = []
    statuses: dict[int, list[dict]] = {}
    with FlyingFleetProcess(specs, plan.frame, wind, speedup=SPEEDUP) as fleet:
        try:
            for spec, v in zip(fleet.vehicles, [*ids, *ids], strict=True):
                shared = spec.sysid in SHARED
                d = _daemon(tmp / str(spec.sysid), spec.connection, spec.sysid, v, plan, shared)
                daemons.append(d)
                d.post_plan(document, "test")
                threads.append(threading.Thread(target=d.run, daemon=True))
                threads[-1].start()
            _wait(lambda: all(d.status.state is State.UPLOADED for d in daemons), 120.0,
                  "every daemon uploads")  # fmt: skip
            uploaded_s = fleet.now_s()
            # vehicle seconds to predict (six predictions share one process here) and fly to A
            t0 = fleet.gps_utc_s() + T0_AHEAD_S
            for d in daemons:
                d.start(_utc_iso(t0))
            t0_s = t0 - fleet.epoch_utc_s
            arrival = max(float(v.trajectory.arrival_s) for v in plan.vehicles)  # type: ignore[union-attr]
            # the slowed clock arrives late (at rate 0.69, 65 s): until all have arrived
            while fleet.now_s() < t0_s + 2.0 * arrival + 30.0:
                for d in daemons:
                    if d.shared is not None:
                        statuses.setdefault(d.config.vehicle.sysid, []).append(d.status_dict())
                if all(d.status.state is State.ARRIVED for d in daemons):
                    break
                fleet.wait_for(fleet.now_s() + 5.0)
            fleet.wait_for(fleet.now_s() + 15.0)  # B is crossed a little after its item passed
            track = fleet.track()
        finally:
            for d in daemons:
                d.stop()
            for t in threads:
                t.join(timeout=30)
            for d in daemons:
                d.vehicle.close()
    starts = [Pose(*v.path.start_pose) for v in plan.vehicles]
    goals = [Pose(*v.path.end_pose) for v in plan.vehicles]
    planned = [float(v.trajectory.arrival_s) for v in plan.vehicles]  # type: ignore[union-attr]
    figures = {
        name: flown_figures(_columns(track, group), ids, starts, goals, planned, t0_s, uploaded_s)
        for name, group in (("shared", SHARED), ("alone", ALONE))
    }
    return {"figures": figures, "statuses": statuses,
            "states": {d.config.vehicle.sysid: d.status.state for d in daemons},
            "reasons": {d.config.vehicle.sysid: d.status.reason for d in daemons}}  # fmt: skip


def test_every_daemon_flies_its_aircraft_to_b(flights):
    assert set(flights["states"].values()) == {State.ARRIVED}, flights["reasons"]


def test_with_the_shared_clock_the_daemons_aircraft_pass_b_together(flights):
    """The goal: B passages within 1 s of each other, while the arrival moved for all (the
    headwind slowed the clock); each daemon alone, uav2 falls behind the others."""
    shared, alone = flights["figures"]["shared"], flights["figures"]["alone"]
    print(f"\nshared: B {shared.arrival_error_s} closest {shared.closest}")
    print(f"alone: B {alone.arrival_error_s} closest {alone.closest}")
    assert alone.arrival_spread_s > 5.0, alone  # without it they spread
    assert shared.arrival_spread_s <= GOAL_S, shared
    assert min(shared.arrival_error_s) > 5.0, shared  # the arrival moved, for everybody


def test_the_daemons_agree_on_one_clock_and_say_so(flights):
    """Vehicle 1 leads while it flies, 2 and 3 follow it; all three took the same lowest rate,
    below 1 (slowed), and GET /status says so."""
    statuses = flights["statuses"]
    for sysid in SHARED:
        keeping = [s["shared_clock"] for s in statuses[sysid] if s["state"] == "keeping_time"]
        assert len(keeping) > 10, statuses[sysid]
        # from the first messages on (a daemon released first keeps its own clock till then)
        for c in keeping[2:]:
            if sysid == 1:
                assert c["mode"] == "leading" and c["leader"] == 1, c
                assert all(p["heard"] == "fresh" for p in c["peers"].values()), c
            elif c["peers"]["1"]["heard"] == "fresh" and c["peers"]["1"]["in_flight"]:
                assert c["mode"] == "following" and c["leader"] == 1, c
        # (a daemon keeping time on its run-in before its clock starts reports "not started")
        started = [c for c in keeping if c["mode"] != "not started"]
        assert min(c["min_rate"] for c in started) < 0.95, keeping
    last = [next(s["shared_clock"] for s in reversed(statuses[k]) if s["state"] == "keeping_time")
            for k in SHARED]  # fmt: skip
    assert max(c["min_rate"] for c in last) - min(c["min_rate"] for c in last) < 0.03, last


# ---- the daemon's adapter, without a flight ------------------------------------------------------


class FakePort:
    def __init__(self):
        self.sent: list[tuple[int, bytes]] = []
        self.inbox: list[tuple[int, bytes]] = []

    def broadcast(self, message_type: int, payload: bytes) -> None:
        self.sent.append((message_type, payload))

    def extensions(self) -> list[tuple[int, bytes]]:
        got, self.inbox = self.inbox, []
        return got


@pytest.fixture(scope="module")
def case1_keeper():
    from daemon_support import case1_plan

    plan = fleet_plan_from_dict(case1_plan())
    return keeper_for(plan, plan.vehicles[0].id)


def test_a_daemon_that_hears_nobody_keeps_its_own_clock_and_says_so(case1_keeper):
    from clotho_mission.control import clock_share as share
    from clotho_mission.daemon.clock_link import SharedClock
    from clotho_mission.daemon.config import SharedClockConfig

    t0 = 1_800_000_000.0
    port = FakePort()
    shared = SharedClock(SharedClockConfig((2, 3)), 1, port)
    assert shared.status(t0)["mode"] == "not started"
    state = case1_keeper.initial()
    assert shared.clock(case1_keeper, state, t0, t0 + 10.0) == (t0 + 10.0, 1.0)  # the plan's
    status = shared.status(t0 + 10.0)
    assert status["mode"] == "alone" and "never heard [2, 3]" in status["note"], status
    assert status["peers"]["2"]["heard"] == "never"
    shared.broadcast(case1_keeper, state, t0, t0 + 10.0)
    ((message_type, payload),) = port.sent
    x = share.decode(message_type, payload)
    assert x is not None and x.sysid == 1 and x.leader == 1 and x.in_flight
    assert not x.active  # not located on its path yet: it does not bound the rate
    assert x.arrival_utc_s == pytest.approx(t0 + case1_keeper.trajectory.arrival_s)


def test_a_daemon_follows_the_lowest_peer_in_flight_and_ignores_the_rest(case1_keeper):
    from clotho_mission.control import clock_share as share
    from clotho_mission.daemon.clock_link import SharedClock
    from clotho_mission.daemon.config import SharedClockConfig

    t0 = 1_800_000_000.0
    port = FakePort()
    shared = SharedClock(SharedClockConfig((1, 3)), 2, port)
    leader = share.ClockInputs(1, t0 + 20.0, True, True, 3.0, 18.0, 11.0, 24.0, t0 + 146,
                               t0 + 15.0, 0.8, 1)  # fmt: skip
    port.inbox = [
        (share.MESSAGE_TYPE + 1, share.encode(replace(leader, rate=0.5))),  # not ours
        (share.MESSAGE_TYPE, share.encode(replace(leader, sysid=9, rate=0.5))),  # not a peer
        (share.MESSAGE_TYPE, share.encode(leader)),
    ]
    tau, rate = shared.clock(case1_keeper, case1_keeper.initial(), t0, t0 + 21.0)
    assert rate == 0.8 and tau == pytest.approx(t0 + 15.0 + 0.8 * 1.0)
    status = shared.status(t0 + 21.0)
    assert status["mode"] == "following" and status["leader"] == 1
    assert status["peers"]["1"]["heard"] == "fresh" and status["peers"]["3"]["heard"] == "never"
    assert status["lag_s"] == pytest.approx(21.0 - 15.8)
    shared.farewell(case1_keeper, case1_keeper.initial(), t0, t0 + 21.0)
    x = share.decode(*port.sent[-1])
    assert x is not None and not x.in_flight and x.leader == 1 and x.rate == 0.8
