"""`start --keep-time`'s loop (issue 9): every vehicle of paper case 3 kept on its schedule from one
process, against simulated vehicles in a wind the plan did not expect.

The vehicles are the pure simulation (src/clotho_mission/sim) behind the loop's port: each
telemetry read advances the simulation to the test clock's time and reports what ArduPlane would
(position, ground velocity, EAS airspeed, wind, current item); each DO_CHANGE_SPEED reaches the
simulated autopilot as the true airspeed ArduPlane would fly for that EAS. Arrival: the crossing
of B's finish line.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.control.telemetry import Telemetry
from clotho_mission.fleet.clock import ManualClock
from clotho_mission.fleet.keeping import keep_fleet_time
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.fleet_flight import start_item
from clotho_mission.sim.wind import Wind

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SITL_LIKE = dict(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)


def isa_sigma(alt_amsl_m):
    """rho / rho0 in the ISA troposphere, written out independently of the project's module."""
    t = 288.15 - 0.0065 * np.asarray(alt_amsl_m, dtype=float)
    return (t / 288.15) ** (9.80665 / (287.05287 * 0.0065) - 1.0)


class SimFleet:
    """The fleet of ``plan`` flying from A at t = 0 (wall ``t0``), behind the loop's port."""

    def __init__(self, plan, wind: Wind, clock: ManualClock, t0: float):
        self.plan, self.wind, self.clock, self.t0 = plan, wind, clock, t0
        self.ids = [v.id for v in plan.vehicles]
        self.home = plan.origin.alt_m
        lo = plan.vehicles[0].aircraft.speed.min_ms
        hi = plan.vehicles[0].aircraft.speed.max_ms
        self.airframe = Airframe(airspeed_min_ms=lo, airspeed_max_ms=hi, **SITL_LIKE)
        self.cm = compile_missions([v.mission.items for v in plan.vehicles], plan.frame)
        starts = [start_item(v.mission.items) for v in plan.vehicles]
        poses = [v.path.start_pose for v in plan.vehicles]
        self.state = vehicle.initial_state(
            len(self.ids),
            east_m=[p[0] for p in poses], north_m=[p[1] for p in poses],
            up_m=[v.altitude_m for v in plan.vehicles], psi_rad=[p[2] for p in poses],
            tas_ms=[float(v.trajectory.v_at(0.0)) for v in plan.vehicles],
            item=[a for a, _ in starts],
            prev_e_m=[self.cm.east_m[i, h] for i, (_, h) in enumerate(starts)],
            prev_n_m=[self.cm.north_m[i, h] for i, (_, h) in enumerate(starts)],
            mission=np.arange(len(self.ids)),
        )  # fmt: skip
        self.arrival = {i: math.nan for i in self.ids}
        self.commands: list[tuple[str, float, float]] = []  # (vehicle, EAS sent, its TAS)
        self._f_prev = [None] * len(self.ids)
        #: per vehicle, the items completed and not yet reported, and (t, seq) of every one
        self._reached: dict[str, list[int]] = {i: [] for i in self.ids}
        self.reached_log: dict[str, list[tuple[float, int]]] = {i: [] for i in self.ids}

    def _eas_to_tas(self, eas, up):
        return np.asarray(eas) / np.sqrt(isa_sigma(self.home + np.asarray(up)))

    def _advance(self) -> None:
        target = self.clock.time() - self.t0
        dt = self.airframe.dt_s
        while self.state.t_s + 0.5 * dt < target:
            before = self.state.item.copy()
            self.state = vehicle.step(self.state, self.cm, self.airframe, self.wind, None,
                                      self._eas_to_tas)  # fmt: skip
            # as ArduPlane: at once, the last item completed (the DO item after a waypoint)
            for i in np.flatnonzero(self.state.item > before):
                if int(self.cm.command[i, int(self.state.item[i])]) == CMD_DO_CHANGE_SPEED:
                    continue  # its DO items run first (reported once they have)
                done = int(self.state.item[i]) - 1
                self._reached[self.ids[i]].append(done)
                self.reached_log[self.ids[i]].append((float(self.state.t_s), done))
            for i, v in enumerate(self.plan.vehicles):
                e, n = float(self.state.east_m[i]), float(self.state.north_m[i])
                be, bn, bh = v.path.end_pose
                f = (e - be) * math.cos(bh) + (n - bn) * math.sin(bh)
                prev = self._f_prev[i]
                if math.hypot(e - be, n - bn) < 150.0:
                    if prev is not None and prev < 0 <= f and math.isnan(self.arrival[v.id]):
                        self.arrival[v.id] = self.state.t_s - dt + dt * (-prev / (f - prev))
                    self._f_prev[i] = f
                else:
                    self._f_prev[i] = None

    def telemetry(self, vehicle_id: str) -> Telemetry:
        self._advance()
        i = self.ids.index(vehicle_id)
        st = self.state
        up = float(st.up_m[i])
        lat, lon, _ = self.plan.frame.to_geodetic(float(st.east_m[i]), float(st.north_m[i]), up)
        ge, gn = st.ground_velocity
        return Telemetry(
            t_utc_s=self.clock.time(),
            mission_seq=int(st.item[i]),
            lat_deg=float(lat),
            lon_deg=float(lon),
            alt_rel_m=up,
            vn_ms=float(gn[i]),
            ve_ms=float(ge[i]),
            airspeed_ms=float(st.tas_ms[i] * np.sqrt(isa_sigma(self.home + up))),
            groundspeed_ms=float(math.hypot(ge[i], gn[i])),
            wind_speed_ms=float(math.hypot(st.wind_e_ms[i], st.wind_n_ms[i])),
        )

    def items_reached(self, vehicle_id: str) -> list[int]:
        self._advance()
        out, self._reached[vehicle_id] = self._reached[vehicle_id], []
        return out

    def change_airspeed(self, vehicle_id: str, airspeed_ms: float) -> None:
        i = self.ids.index(vehicle_id)
        tas = np.full(len(self.ids), np.nan)
        tas[i] = float(self._eas_to_tas(airspeed_ms, float(self.state.up_m[i])))
        self.commands.append((vehicle_id, airspeed_ms, float(tas[i])))
        self.state = vehicle.command_airspeed(self.state, self.airframe, tas)


def fly_kept(plan, wind: Wind, fleet_cls=SimFleet, after_s: float = 5.0, **keep_kw):
    """The fleet released a little before A (the loop waits for the plan's t = 0), kept by the
    loop until it stops, then flown on ``after_s`` more (the loop stops when the last vehicle's
    mission sequences B, which its autopilot does a little before it crosses B): the loop's
    final rows, each vehicle's crossing of B against the plan, and the simulated fleet."""
    clock = ManualClock()
    t0 = clock.time() + 2.0
    fleet = fleet_cls(plan, wind, clock, t0)
    rows = keep_fleet_time(plan, {i: t0 for i in fleet.ids}, fleet, clock, period_s=1.0, **keep_kw)
    clock.advance(after_s)
    fleet.telemetry(fleet.ids[0])
    planned = {v.id: v.trajectory.arrival_s for v in plan.vehicles}
    return rows, {i: fleet.arrival[i] - planned[i] for i in fleet.ids}, fleet


@pytest.fixture(scope="module")
def case3():
    return plan_scenario(load_scenario(MISSIONS / "paper_case3.yaml"))


def test_the_ground_station_keeps_every_vehicle_on_time_in_a_6ms_wind(case3):
    """6 m/s from 270, unknown to the plan: uav3's 12.8 m/s stretch needs 6.8 m/s of airspeed,
    a little under the law's wind floor (6.95 m/s TAS); every vehicle still passes B within 1 s.
    Until the keeper answered MISSION_ITEM_REACHED (2026-12-17) each speed item of uav3's
    mission undid its command for up to a round and it passed B 2.3 s early."""
    tables = []
    rows, errors, fleet = fly_kept(case3, Wind.constant(6.0, 270.0), on_rows=tables.append)
    assert [r.state for r in rows] == ["passed B"] * len(fleet.ids)
    assert all(abs(e) <= 1.0 for e in errors.values()), errors
    # the loop's own timing of B agrees with the simulated crossing of B's finish line
    for r in rows:
        assert r.arrival_error_s == pytest.approx(errors[r.id], abs=0.5)
    # the table showed each vehicle's schedule error while it flew, and no command before A but
    # on the run-in's line (uav2 starts on it)
    assert tables[0][0].state == "before A"
    assert all(r.commands == 0 for r in tables[0] if r.state == "before A")
    assert any(abs(r.error_m) > 1.0 for table in tables for r in table if r.state == "keeping")
    # every command (EAS) is a true airspeed inside the aircraft's range, and is not that TAS
    speed = case3.vehicles[0].aircraft.speed
    assert fleet.commands
    assert all(speed.min_ms <= tas <= speed.max_ms for _, _, tas in fleet.commands)
    assert all(eas < tas for _, eas, tas in fleet.commands)


def test_cli_start_keep_time_keeps_the_released_vehicles_from_their_t0(
    tmp_path, monkeypatch, capsys
):
    """`start --keep-time` hands the loop the plan, each released vehicle's T0 (its predicted
    passage of A) and the time scale; --json prints the release and the final rows together."""
    import argparse
    import json

    from clotho_mission.cli import start_cmd
    from clotho_mission.fleet import keeping
    from clotho_mission.fleet.release import ReleaseResult
    from daemon_support import case1_plan

    (tmp_path / "fleet_plan.json").write_text(json.dumps(case1_plan()))
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(
        "plan: fleet_plan.json\nvehicles:\n"
        "  uav1: {connection: 'udpout:127.0.0.1:9', sysid: 7, autopilot: ardupilot}\n"
    )
    t0 = 1_800_000_100.0
    monkeypatch.setattr(  # start imports the release when it runs: patched where it is looked up
        "clotho_mission.fleet.release.release_fleet",
        lambda *a, **k: [
            ReleaseResult("uav1", 3, True, 1_800_000_080.0, sysid=7, predicted_a_utc_s=t0)
        ],  # fmt: skip
    )
    seen = {}

    arrival_error = {"s": 0.4}

    def fake_keep(plan, t0s, port, clock, *, time_scale, on_rows, airspeed_ranges):
        seen.update(plan=plan, t0s=t0s, time_scale=time_scale, links=port.links)
        row = keeping.KeepingRow("uav1", 160.0, 2838.0, math.nan, math.nan, 18.5, "passed B", 12,
                                 arrival_error_s=arrival_error["s"], min_rate=0.93)  # fmt: skip
        on_rows([row])
        return [row]

    monkeypatch.setattr(keeping, "keep_fleet_time", fake_keep)
    # the vehicle's airspeed range is read from it; this one answers nothing (the plan's range)
    monkeypatch.setattr(start_cmd, "airspeed_range", lambda *a: (None, None))
    parser = argparse.ArgumentParser()
    start_cmd.register(parser.add_subparsers())
    args = parser.parse_args(
        ["start", "--fleet", str(fleet), "--keep-time", "--time-scale", "10", "--json"]
    )
    assert args.func(args, ManualClock()) == 0
    out = json.loads(capsys.readouterr().out)
    assert seen["t0s"] == {"uav1": t0} and seen["time_scale"] == 10.0
    assert [v.id for v in seen["plan"].vehicles] == ["uav1"] and seen["links"]["uav1"][1] == 7
    assert out["vehicles"][0]["acknowledged"] and out["keep_time"][0]["state"] == "passed B"
    assert out["summary"]["on_time"] and out["summary"]["min_rate"] == 0.93
    # past B 1.5 s late: the flight did not keep time, and the exit status and table say so
    arrival_error["s"] = 1.5
    assert args.func(args, ManualClock()) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["summary"]["late"] == ["uav1"] and out["summary"]["arrival_tolerance_s"] == 1.0
    args = parser.parse_args(["start", "--fleet", str(fleet), "--keep-time", "--time-scale", "10"])
    assert args.func(args, ManualClock()) == 1
    text = capsys.readouterr().out
    assert "+1.50" in text and "not on time (beyond 1 s): uav1" in text
    args = parser.parse_args(
        ["start", "--fleet", str(fleet), "--keep-time", "--arrival-tolerance", "2", "--json"]
    )
    assert args.func(args, ManualClock()) == 0


def test_cli_start_keep_time_is_refused_without_a_plan_before_any_release(tmp_path, monkeypatch):
    import argparse

    from clotho_mission.cli import start_cmd
    from clotho_mission.errors import InputError

    fleet = tmp_path / "fleet.yaml"
    (tmp_path / "uav1.waypoints").write_text("QGC WPL 110\n")
    fleet.write_text(
        "vehicles:\n  uav1: {connection: 'udpout:127.0.0.1:9', sysid: 7, mission: uav1.waypoints}\n"
    )
    released = []
    monkeypatch.setattr(
        "clotho_mission.fleet.release.release_fleet", lambda *a, **k: released.append(1) or []
    )
    parser = argparse.ArgumentParser()
    start_cmd.register(parser.add_subparsers())
    args = parser.parse_args(["start", "--fleet", str(fleet), "--keep-time"])
    with pytest.raises(InputError, match="--keep-time"):
        args.func(args)
    assert released == []


def test_one_vehicle_short_of_speed_slows_the_fleet_together_on_the_shared_clock(case3):
    """A 6 m/s headwind the plan did not expect, and uav2 only commandable up to 19 m/s EAS: it
    cannot keep its schedule. On the shared clock every vehicle slows with it, so they pass B
    together (their relative timing kept) and the reported deviation is the arrival's delay;
    each keeping the plan's own time alone, uav2 falls behind the others."""
    wind = Wind.constant(6.0, 225.0 - 180.0)  # from 45 deg: against the fleet's north-east route
    ranges = {"uav2": (None, 19.0)}

    def fly(shared):
        kw = {} if shared else {"shared_clock": None}
        # 30 s on: the last one flies on to B after its item moved past it
        rows, errors, _ = fly_kept(case3, wind, after_s=30.0, airspeed_ranges=ranges, **kw)
        return rows, errors

    alone_rows, alone = fly(False)
    rows, shared = fly(True)
    assert max(alone.values()) - min(alone.values()) > 5.0, alone
    assert max(shared.values()) - min(shared.values()) <= 1.0, shared
    assert min(shared.values()) > 5.0  # the arrival moved, for everybody
    assert rows[0].min_rate < 0.95
    # the deviation the clock reported before the end is the delay they flew (within 2 s)
    assert rows[0].arrival_deviation_s == pytest.approx(np.mean(list(shared.values())), abs=2.0)


class StaleSimFleet(SimFleet):
    """The fleet as a ground station sees ArduPlane's default 1 Hz position stream: every read
    returns the newest sample that is ``lag_s`` old, stamped with its own time."""

    lag_s = 1.0

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._history: dict[str, list[Telemetry]] = {i: [] for i in self.ids}

    def telemetry(self, vehicle_id: str) -> Telemetry:
        for i in self.ids:  # every vehicle's sample now, as the stream delivers them
            self._history[i].append(super().telemetry(i))
        now = self.clock.time()
        mine = self._history[vehicle_id]
        while len(mine) > 1 and mine[1].t_utc_s <= now - self.lag_s + 1e-9:
            del mine[0]
        return mine[0]


def test_a_position_that_waited_in_the_queue_is_kept_at_its_own_time(case3):
    """Still air, positions 1 s old when read: kept at the instant each was received, every
    vehicle passes B within 0.3 s of the plan (measured 0.00-0.06 s); kept at the reading's
    instant, each believed itself 1 s behind and passed 0.94-1.00 s early (SITL's fleets were
    0.2-0.85 s early)."""
    rows, errors, _ = fly_kept(case3, Wind.constant(0.0, 0.0), StaleSimFleet, after_s=30.0)
    assert all(abs(e) <= 0.3 for e in errors.values()), errors
    assert all(r.state == "passed B" for r in rows), rows
    # and the loop's own timing of B agrees (it was 1 s off: `start --keep-time` called a
    # vehicle late that SITL measured 0.2 s early)
    for r in rows:
        assert r.arrival_error_s == pytest.approx(errors[r.id], abs=0.3)


def test_the_telemetrys_time_is_the_positions_reception():
    """read_telemetry stamps a sample with the position's reception (pymavlink's _timestamp, host
    seconds), on the caller's clock: 0.8 host s ago is 2.4 s ago on a clock 3x the host's."""
    import time as _time

    from clotho_mission.fleet.keeping import read_telemetry

    class Msg:
        def __init__(self, kind, **fields):
            self.kind, self._timestamp = kind, _time.time() - 0.8
            self.__dict__.update(fields)

        def get_type(self):
            return self.kind

    class Link:
        def __init__(self):
            self.queue = [Msg("GLOBAL_POSITION_INT", lat=411155000, lon=141781000,
                              relative_alt=100000, vx=0, vy=1800)]  # fmt: skip

        def recv(self, types, **_kw):
            for k, m in enumerate(self.queue):
                if m.get_type() in types:
                    return self.queue.pop(k)
            return None

    clock = ManualClock(wall_s=2_000_000_000.0)
    assert read_telemetry(Link(), 1, 1, clock).t_utc_s == pytest.approx(clock.time() - 0.8, abs=0.05)
    slow = read_telemetry(Link(), 1, 1, clock, clock_per_host_s=3.0)
    assert slow.t_utc_s == pytest.approx(clock.time() - 2.4, abs=0.15)


def test_each_speed_item_that_overwrote_the_keepers_command_is_undone_at_once(case3):
    """The simulated vehicles report each completed item at once (MISSION_ITEM_REACHED, as
    ArduPlane does) and MISSION_CURRENT only at the rounds; wherever a DO_CHANGE_SPEED item of
    the route ran while the keeper had a command out, the keeper's command went out again
    within 0.3 s of vehicle time (the poll is 0.25 s), not at the next round (1 s)."""
    from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED

    records = []
    _, _, fleet = fly_kept(
        case3, Wind.constant(6.0, 270.0), on_record=records.append, fleet_cls=SlowSeqSimFleet
    )
    undone = [e for e in records if e.note.startswith("item undone")]
    assert len(undone) >= 5
    fleet_items = {v.id: v.mission.items for v in case3.vehicles}
    for k, e in enumerate(records):
        if not e.note.startswith("item undone"):
            continue
        items = fleet_items[e.id]
        assert items[e.mission_seq].command == CMD_DO_CHANGE_SPEED  # the speed item that ran
        before = [r for r in records[:k] if r.id == e.id and r.sent_ms is not None]
        assert e.sent_ms == pytest.approx(before[-1].sent_ms)  # the keeper's last command
        reached_at = [t for t, seq in fleet.reached_log[e.id] if seq == e.mission_seq]
        # the sim steps to the nearest of its 0.1 s ticks: up to half of one ahead of the clock
        assert -0.051 <= (e.t_utc_s - fleet.t0) - reached_at[0] <= 0.3


def test_a_vehicle_held_at_the_wind_floor_hastens_the_fleet_together(case3):
    """8 m/s from 270 (the plan knows no wind): uav3's 12.8 m/s stretch needs 4.8 m/s of
    airspeed, far below the law's wind floor (9 m/s), so it cannot keep its schedule; the shared
    clock must count on the floor the law keeps (not the range's minimum) and hasten every
    vehicle with it: the arrivals stay within 1 s of each other and the deviation the clock
    reports is the one flown (within 2 s). (In 6 m/s, the case this test flew until the keeper
    answered the speed items at once, uav3 now keeps its own schedule.)"""
    rows, errors, _ = fly_kept(case3, Wind.constant(8.0, 270.0))
    assert max(errors.values()) - min(errors.values()) <= 1.0, errors
    assert rows[0].max_rate > 1.05, rows[0]
    assert rows[0].arrival_deviation_s == pytest.approx(np.mean(list(errors.values())), abs=2.0)


def test_the_keep_log_holds_every_command_the_vehicles_received(case3, tmp_path):
    """``on_record`` (``start --keep-log``): one record per vehicle per round with telemetry, and
    the airspeeds in it are exactly the DO_CHANGE_SPEEDs the simulated vehicles received, in
    order; the schedule time follows the clock's rate; the JSONL file reads back the same."""
    from clotho_mission.formats.jsonl import JsonLines

    records = []
    log = JsonLines(tmp_path / "keep.jsonl")

    def record(entry):
        records.append(entry)
        log.append(dataclasses.asdict(entry))

    rows, _, fleet = fly_kept(case3, Wind.constant(6.0, 270.0), on_record=record)
    for r in rows:
        mine = [e for e in records if e.id == r.id]
        sent = [e.sent_ms for e in mine if e.sent_ms is not None]
        assert sent == [a for v, a, _ in fleet.commands if v == r.id] and len(sent) == r.commands
        rounds = [e for e in mine if not e.note.startswith("item ")]
        assert all(e.airspeed_ms is not None for e in rounds)
        t = np.array([e.t_utc_s for e in rounds])
        tau = np.array([e.tau_s for e in rounds])
        rate = np.array([e.rate for e in rounds])
        assert np.all(np.diff(t) > 0)
        # between two rounds the schedule time moves by about the rate times the vehicle time
        assert np.allclose(np.diff(tau), rate[1:] * np.diff(t), atol=0.2)
    saturated = [e for e in records if e.saturated and e.sent_ms is not None]
    assert saturated and all(e.floor_ms >= 6.95 - 1e-9 for e in saturated)
    back = log.entries()
    assert len(back) == len(records) and back[-1]["id"] == records[-1].id
    assert back[-1]["tau_s"] == records[-1].tau_s


class SlowSeqSimFleet(SimFleet):
    """MISSION_CURRENT once a vehicle second, as ArduPlane streams it (the round's telemetry
    carries the item of the last whole second)."""

    def telemetry(self, vehicle_id: str) -> Telemetry:
        tel = super().telemetry(vehicle_id)
        t_whole = math.floor(self.state.t_s)
        later = [seq for t, seq in self.reached_log[vehicle_id] if t > t_whole]
        # completed since the last whole second: it was still on the first of those then
        return tel if not later else replace(tel, mission_seq=later[0])


class NoGroundSpeedSimFleet(StaleSimFleet):
    """The fleet's positions 1 s old when read, as StaleSimFleet, and without VFR_HUD's ground
    speed (a stream the autopilot was not asked for)."""

    def telemetry(self, vehicle_id: str) -> Telemetry:
        return replace(super().telemetry(vehicle_id), groundspeed_ms=None)


def _wide_b(plan, radius_m: float):
    """``plan`` with B's acceptance radius (its NAV_WAYPOINT's param2) set to ``radius_m``."""
    from clotho_mission.control.progress import PathTrack
    from clotho_mission.fleet.keeper import route_items

    vehicles = []
    for v in plan.vehicles:
        b = route_items(plan, v.mission.items, PathTrack.from_path(v.path)).seqs[-1]
        items = tuple(replace(it, param2=radius_m) if k == b else it
                      for k, it in enumerate(v.mission.items))  # fmt: skip
        vehicles.append(replace(v, mission=replace(v.mission, items=items)))
    return replace(plan, vehicles=tuple(vehicles))


def test_the_loop_times_b_at_its_finish_line_not_at_the_autopilots_switch(case3):
    """The autopilot moves on to the item after B up to B's acceptance radius before it (60 m
    here: 3 s at 20 m/s). The loop times B where the aircraft crosses B's finish line, between
    two fixes, as the simulated truth and the SITL harness do: within 0.05 s of the simulated
    crossing, with positions once a second, 1 s old, and no VFR_HUD ground speed. Before, it timed
    B at the step that saw the switch (without a ground speed) or extrapolated from the last fix
    before it: here 2-3 s early; in ArduPlane SITL `start --keep-time` called a vehicle 1.1 s early
    that the harness measured 0.5 s late (case 3 in 10 m/s from 90, given)."""
    plan = _wide_b(case3, 60.0)
    rows, errors, _ = fly_kept(plan, Wind.constant(0.0, 0.0), NoGroundSpeedSimFleet, after_s=30.0)
    assert all(r.state == "passed B" for r in rows), rows
    for r in rows:
        assert r.arrival_error_s == pytest.approx(errors[r.id], abs=0.05)
