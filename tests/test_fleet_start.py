"""`start`: release from the hold at one moment, on an injected clock, against real peers."""

from __future__ import annotations

import argparse
import json
import math
import threading
import time
from pathlib import Path

import pytest
import yaml

from clotho_mission.cli import start_cmd
from clotho_mission.cli.start_cmd import parse_utc
from clotho_mission.errors import InputError, MissionError
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.release import (
    COMMAND_LATENCY_S,
    Observation,
    PlannedRelease,
    eas_to_tas,
    release_fleet,
    release_geometry,
    release_item,
    wait_until,
)
from clotho_mission.fleet.release_timing import TRACK_PERIOD_S
from clotho_mission.fleet.runner import upload_fleet
from clotho_mission.flight.release_model import PursuitModel, time_to_pass
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mavlink.sim import SimulatedFleet
from clotho_mission.mission.items import MissionItem, deg_to_e7
from clotho_mission.scenario.model import Origin
from test_fleet_runner import at_home, fleet_config, make_mission


class WallClock:
    """Real monotonic time (the links and the protocol run on it), but a wall clock that only
    moves when slept on: `--at` an hour ahead returns at once and the test sees when."""

    def __init__(self, wall_s: float) -> None:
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
            self._wall += seconds
            self.slept += seconds


def item(seq: int, command: int) -> MissionItem:
    return MissionItem(seq, 3, command, x=410000000 + seq, y=140000000, z=100.0)


def test_release_item_is_the_first_waypoint_after_the_hold():
    # home, takeoff, waypoint (before the hold), hold, speed change, route waypoint, ...
    items = [
        item(0, 16),
        item(1, 22),
        item(2, 16),
        item(3, 17),
        item(4, 178),
        item(5, 16),
        item(6, 16),
    ]
    assert release_item(items) == 5


def test_release_item_refuses_a_mission_without_a_hold_or_route():
    with pytest.raises(MissionError, match="no NAV_LOITER_UNLIM hold"):
        release_item([item(0, 16), item(1, 16)], "uav1")
    with pytest.raises(MissionError, match="no NAV_WAYPOINT after the hold"):
        release_item([item(0, 16), item(1, 17), item(2, 20)], "uav1")


def test_wait_until_sleeps_on_the_clock_in_short_steps():
    clock = WallClock(1000.0)
    wait_until(1004.5, clock)
    assert clock.time() == pytest.approx(1004.5) and clock.slept == pytest.approx(4.5)
    wait_until(10.0, clock)  # in the past: at once
    assert clock.slept == pytest.approx(4.5)


def test_parse_utc_accepts_only_utc():
    assert parse_utc("2026-12-14T22:30:00Z") == 1797287400.0
    assert parse_utc("2026-12-14T22:30:00+00:00") == 1797287400.0
    with pytest.raises(InputError, match="expected a UTC time"):
        parse_utc("2026-12-14T22:30:00+01:00")
    with pytest.raises(InputError, match="ISO 8601"):
        parse_utc("tomorrow")


def test_simultaneous_start_at_a_moment_releases_every_vehicle_to_its_first_route_item(
    tmp_path: Path,
):
    with SimulatedFleet.start(sysids=[31, 32, 33]) as sim:
        vehicles = {
            f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid} for v in sim.vehicles
        }
        config = fleet_config(tmp_path, vehicles)
        missions = {
            name: VehicleMission(name, make_mission(20 + i, 41.0 + i), "ardupilot", "test")
            for i, name in enumerate(vehicles)
        }
        for v, name in zip(sim.vehicles, vehicles, strict=True):
            at_home(v, missions[name].items)
        assert all(r.verified for r in upload_fleet(config, missions))
        clock = WallClock(1_800_000_000.0)
        at = clock.time() + 3600.0
        results = release_fleet(config, missions, at_utc_s=at, clock=clock, simultaneous=True)
        current = [v.state().current_seq for v in sim.vehicles]
    assert [r.acknowledged for r in results] == [True, True, True], results
    assert [r.seq for r in results] == [3, 3, 3]  # home, takeoff, hold, then the route
    assert current == [3, 3, 3]
    assert clock.slept == pytest.approx(3600.0)
    assert all(r.sent_at_utc_s is not None and r.sent_at_utc_s >= at for r in results)


def test_no_vehicle_is_released_when_one_is_not_ready(tmp_path: Path):
    with SimulatedFleet.start(sysids=[41, 42]) as sim:
        ready, stale = sim.vehicles
        vehicles = {
            "ready": {"connection": ready.connection, "sysid": 41},
            "stale": {"connection": stale.connection, "sysid": 42},
        }
        config = fleet_config(tmp_path, vehicles)
        uploaded = {
            n: VehicleMission(n, make_mission(15, 44.0), "ardupilot", "t") for n in vehicles
        }
        at_home(ready, uploaded["ready"].items)
        at_home(stale, uploaded["stale"].items)
        assert all(r.verified for r in upload_fleet(config, uploaded))
        # the plan for "stale" has changed since its upload: its mission on board is outdated
        planned = dict(
            uploaded, stale=VehicleMission("stale", make_mission(15, 45.0), "ardupilot", "t")
        )
        results = release_fleet(config, planned, simultaneous=True)
        current = [v.state().current_seq for v in sim.vehicles]
    by_id = {r.id: r for r in results}
    assert not by_id["stale"].acknowledged
    assert "the mission on board differs from the plan" in (by_id["stale"].error or "")
    assert not by_id["ready"].acknowledged
    assert (
        by_id["ready"].error == "not released: stale not ready (use --partial to release the rest)"
    )
    assert 3 not in current  # nobody was moved to the route


# ---- timed release: every vehicle over its start point A at one instant --------------------

ORIGIN = Origin(41.1155, 14.1781, 50.0)
FRAME = EnuFrame(ORIGIN)
SPEED = 20.0
RADIUS = 120.0
#: per vehicle: A (ENU), start heading (ENU rad), phase on its hold circle at the test's start
TIMED = [((0.0, 0.0), 0.0, 0.3), ((1000.0, -1000.0), math.pi / 2, 2.4), ((200.0, -700.0), 0.8, 4.4)]


def timed_mission(a: tuple[float, float], heading: float) -> tuple[MissionItem, ...]:
    """home, takeoff, DO_CHANGE_SPEED, the hold 400 m upstream of A (clockwise), A, the route."""

    def wp(seq: int, command: int, e: float, n: float, **kw: float) -> MissionItem:
        lat, lon, _ = FRAME.to_geodetic(e, n)
        return MissionItem(seq, 3, command, x=deg_to_e7(lat), y=deg_to_e7(lon), z=100.0, **kw)

    hold = (a[0] - 400 * math.cos(heading), a[1] - 400 * math.sin(heading))
    items = [
        wp(0, 16, 0.0, 0.0),
        MissionItem(1, 3, 22, param1=10.0, z=50.0),
        MissionItem(2, 2, 178, param1=0.0, param2=SPEED, param3=-1.0),
        wp(3, 17, *hold, param3=RADIUS),
        wp(4, 16, *a),
    ]
    items += [
        wp(
            i,
            16,
            a[0] + 100 * (i - 4) * math.cos(heading),
            a[1] + 100 * (i - 4) * math.sin(heading),
        )
        for i in range(5, 9)
    ]
    return tuple(items)


class ThreadClock:
    """A wall clock per thread that moves only when that thread sleeps on it (real monotonic
    time for the links). Threads start at the creating thread's time. Several vehicle threads
    waiting for their own instants each arrive exactly, as on a real clock, and nobody sleeps."""

    def __init__(self, wall_s: float) -> None:
        self._main = threading.get_ident()
        self._times = {self._main: wall_s}
        self._lock = threading.Lock()

    def monotonic(self) -> float:
        return time.monotonic()

    def time(self) -> float:
        me = threading.get_ident()
        with self._lock:
            return self._times.setdefault(me, self._times[self._main])

    def sleep(self, seconds: float) -> None:
        now = self.time()
        with self._lock:
            self._times[threading.get_ident()] = now + max(seconds, 0.0)


class CirclingFleet:
    """Positions of aircraft circling their holds clockwise, as functions of the injected wall
    clock: the position source the MAVSDK simulated vehicles cannot be (they publish none)."""

    def __init__(
        self,
        sysids: list[int],
        clock: ThreadClock,
        silent: tuple[int, ...] = (),
        crossing: tuple[int, ...] = (),
    ):
        self.start_s = clock.time()
        self.sysids = sysids
        self.silent = silent
        self.crossing = crossing  # flying straight across the circle (joining it), never round
        self.reads: list[tuple[int, float]] = []

    def hold(self, index: int) -> tuple[float, float, float]:
        (ae, an), heading, phase0 = TIMED[index]
        return ae - 400 * math.cos(heading), an - 400 * math.sin(heading), phase0

    def enu(self, sysid: int, t: float) -> tuple[float, float, float, float]:
        ce, cn, phase0 = self.hold(self.sysids.index(sysid))
        phase = phase0 - SPEED / RADIUS * (t - self.start_s)
        course = phase - math.pi / 2
        return (
            ce + RADIUS * math.cos(phase),
            cn + RADIUS * math.sin(phase),
            SPEED * math.cos(course),
            SPEED * math.sin(course),
        )

    def __call__(self, link, sysid: int, compid: int, clock) -> Observation | None:
        now = clock.time()
        self.reads.append((sysid, now))
        if sysid in self.silent:
            return None
        e, n, ve, vn = self.enu(sysid, now)
        if sysid in self.crossing:
            ce, cn, _ = self.hold(self.sysids.index(sysid))
            e, n, ve, vn = ce, cn - RADIUS, 0.0, SPEED  # on the circle, heading for the centre
        lat, lon, _ = FRAME.to_geodetic(e, n)
        return Observation(now, float(lat), float(lon), vn, ve)

    def passage(self, sysid: int, release_s: float) -> float:
        """When the aircraft released at ``release_s`` passes A (the model, from that state, at
        sea level: the observations carry no altitude, so TAS = EAS)."""
        e, n, ve, vn = self.enu(sysid, release_s)
        (ae, an), _, _ = TIMED[self.sysids.index(sysid)]
        model = PursuitModel(lag_s=COMMAND_LATENCY_S)  # what release_fleet adds at time scale 1
        ce, cn, _ = self.hold(self.sysids.index(sysid))
        t = time_to_pass(
            e, n, math.atan2(vn, ve), SPEED, (ae, an), model, -SPEED / RADIUS, (ce, cn)
        )
        return release_s + float(t[0])


def _timed_fleet(tmp_path: Path, sim: SimulatedFleet):
    vehicles = {
        f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid} for v in sim.vehicles
    }
    config = fleet_config(tmp_path, vehicles)
    missions = {
        name: VehicleMission(name, timed_mission(*TIMED[i][:2]), "ardupilot", "test")
        for i, name in enumerate(vehicles)
    }
    assert all(r.verified for r in upload_fleet(config, missions))
    return vehicles, config, missions


def test_timed_start_puts_every_vehicle_over_a_at_one_instant(tmp_path: Path):
    with SimulatedFleet.start(sysids=[51, 52, 53]) as sim:
        vehicles, config, missions = _timed_fleet(tmp_path, sim)
        clock = ThreadClock(1_800_000_000.0)
        circling = CirclingFleet([51, 52, 53], clock)
        schedules: list = []
        results = release_fleet(
            config, missions, clock=clock, position_source=circling, on_schedule=schedules.append
        )
        current = [v.state().current_seq for v in sim.vehicles]
    assert [r.acknowledged for r in results] == [True, True, True], results
    assert current == [4, 4, 4]
    (rows,) = schedules  # printed once, before the first release
    t0 = rows[0].predicted_a_utc_s
    assert all(r.predicted_a_utc_s == t0 for r in rows + results)
    assert t0 > circling.start_s
    releases = [r.release_at_utc_s for r in results]
    assert max(releases) - min(releases) > 1.0  # each its own moment
    for sysid, r in zip([51, 52, 53], results, strict=True):
        assert r.sent_at_utc_s >= r.release_at_utc_s
        # flown from where the aircraft is at its release, it passes A at T0
        assert circling.passage(sysid, r.release_at_utc_s) == pytest.approx(t0, abs=0.1)
    # each vehicle read for the schedule (once more for the WIND it does not send), every
    # TRACK_PERIOD_S of vehicle time until 10 s before its release, then 10 and 3 s before it:
    # one reading per correction the release reports
    for sysid, r in zip([51, 52, 53], results, strict=True):
        leads = [c.lead_s for c in r.corrections]
        assert leads[-2:] == [10.0, 3.0], leads
        assert all(a - b == TRACK_PERIOD_S for a, b in zip(leads[:-2], leads[1:-1])), leads
        assert sum(1 for s, _ in circling.reads if s == sysid) == 2 + len(leads)


def test_timed_start_at_means_the_instant_the_fleet_passes_a(tmp_path: Path):
    with SimulatedFleet.start(sysids=[54, 55, 56]) as sim:
        _, config, missions = _timed_fleet(tmp_path, sim)
        clock = ThreadClock(1_800_000_000.0)
        circling = CirclingFleet([54, 55, 56], clock)
        at = clock.time() + 3600.0
        results = release_fleet(
            config, missions, at_utc_s=at, clock=clock, position_source=circling
        )
    assert all(r.acknowledged for r in results), results
    assert all(r.predicted_a_utc_s == at for r in results)
    # positions were read shortly before, not an hour ahead of the releases
    assert min(t for _, t in circling.reads) > at - 300.0
    for sysid, r in zip([54, 55, 56], results, strict=True):
        assert at - 60.0 < r.release_at_utc_s < at
        assert circling.passage(sysid, r.release_at_utc_s) == pytest.approx(at, abs=0.1)


def test_timed_start_refuses_an_at_the_fleet_cannot_make(tmp_path: Path):
    with SimulatedFleet.start(sysids=[57, 58]) as sim:
        _, config, missions = _timed_fleet(tmp_path, sim)
        clock = ThreadClock(1_800_000_000.0)
        circling = CirclingFleet([57, 58], clock)
        results = release_fleet(
            config, missions, at_utc_s=clock.time() + 2.0, clock=clock, position_source=circling
        )
        current = [v.state().current_seq for v in sim.vehicles]
    assert not any(r.acknowledged for r in results)
    assert all("--at is too early" in (r.error or "") for r in results), results
    assert 4 not in current


def test_a_vehicle_without_a_position_is_not_released_and_says_why(tmp_path: Path):
    with SimulatedFleet.start(sysids=[61, 62]) as sim:
        _, config, missions = _timed_fleet(tmp_path, sim)
        clock = ThreadClock(1_800_000_000.0)
        circling = CirclingFleet([61, 62], clock, silent=(62,))
        results = release_fleet(config, missions, clock=clock, position_source=circling)
        current = [v.state().current_seq for v in sim.vehicles]
    by_id = {r.id: r for r in results}
    assert not by_id["uav62"].acknowledged
    assert "reports no position (GLOBAL_POSITION_INT)" in (by_id["uav62"].error or "")
    assert "--simultaneous" in (by_id["uav62"].error or "")
    assert (
        by_id["uav61"].error == "not released: uav62 not ready (use --partial to release the rest)"
    )
    assert 4 not in current  # nobody was moved to the route, nobody released at one moment


def test_cli_start_on_simulated_vehicles_without_positions(tmp_path: Path, monkeypatch, capsys):
    # MAVSDK's vehicles answer no GLOBAL_POSITION_INT request: the default timed start says so
    # and releases nobody; --simultaneous releases them together.
    with SimulatedFleet.start(sysids=[63, 64]) as sim:
        vehicles, config, missions = _timed_fleet(tmp_path, sim)
        fleet_file = tmp_path / "fleet.yaml"
        fleet_file.write_text(
            yaml.safe_dump(
                {
                    "plan": "fleet_plan.json",
                    "vehicles": vehicles,
                    "link": {"timeout_s": 0.3, "retries": 3},
                }
            ),
            encoding="utf-8",
        )
        monkeypatch.setattr(start_cmd, "load_missions", lambda _config: missions)
        parser = argparse.ArgumentParser()
        start_cmd.register(parser.add_subparsers())
        timed = parser.parse_args(["start", "--fleet", str(fleet_file)])
        assert timed.func(timed) == 1
        out = capsys.readouterr().out
        assert "reports no position" in out and "--simultaneous" in out
        assert [v.state().current_seq for v in sim.vehicles] != [4, 4]
        together = parser.parse_args(
            ["start", "--fleet", str(fleet_file), "--simultaneous", "--json"]
        )
        assert together.func(together) == 0
        rows = json.loads(capsys.readouterr().out)["vehicles"]
        current = [v.state().current_seq for v in sim.vehicles]
    assert [row["acknowledged"] for row in rows] == [True, True]
    assert current == [4, 4]


def test_release_geometry_reads_the_hold_its_speed_and_a():
    g = release_geometry(timed_mission((0.0, 0.0), 0.0), 4, "uav1")
    assert g.radius_m == RADIUS and g.clockwise and g.airspeed_ms == SPEED
    frame, hold, target = g.local()
    assert (hold.east_m, hold.north_m) == pytest.approx((-400.0, 0.0), abs=0.05)
    with pytest.raises(MissionError, match="no NAV_LOITER_UNLIM hold before item 1"):
        release_geometry(timed_mission((0.0, 0.0), 0.0), 1, "uav1")


def test_commanded_airspeed_is_flown_as_true_airspeed():
    # ISA: rho(1000 m) / rho0 = 0.9075, so TAS = EAS / sqrt(0.9075)
    assert eas_to_tas(0.0) == 1.0
    assert eas_to_tas(1000.0) == pytest.approx(1 / math.sqrt(0.9075), rel=1e-3)


def test_the_schedule_is_printed_with_release_and_predicted_a(capsys):
    rows = [
        PlannedRelease("uav1", 1797287400.0, 1797287425.5, 25.5),
        PlannedRelease("uav2", 1797287404.25, 1797287425.5, 21.25),
    ]
    start_cmd.print_schedule(rows)
    out = capsys.readouterr().out
    assert "release at (UTC)" in out and "predicted A at (UTC)" in out
    assert "2026-12-14T22:30:00.000+00:00" in out and "2026-12-14T22:30:04.250+00:00" in out
    assert out.count("2026-12-14T22:30:25.500+00:00") == 2 and "21.2" in out


def test_an_aircraft_not_yet_circling_its_hold_is_not_timed(tmp_path: Path):
    with SimulatedFleet.start(sysids=[65, 66]) as sim:
        _, config, missions = _timed_fleet(tmp_path, sim)
        clock = ThreadClock(1_800_000_000.0)
        circling = CirclingFleet([65, 66], clock, crossing=(66,))
        results = release_fleet(config, missions, clock=clock, position_source=circling)
        current = [v.state().current_seq for v in sim.vehicles]
    by_id = {r.id: r for r in results}
    assert "is not circling its hold" in (by_id["uav66"].error or "")
    assert not by_id["uav65"].acknowledged and 4 not in current
    assert len([s for s, _ in circling.reads if s == 66]) > 10  # it was re-read, then given up


def test_cli_passes_the_aircraft_navigation_tuning_to_the_release_model(tmp_path, monkeypatch):
    seen = {}

    def fake_release(config, missions, **kwargs):
        seen.update(kwargs)
        return []

    # the command imports the fleet stage when it runs: patch it where it is looked up then
    monkeypatch.setattr("clotho_mission.fleet.config.load_fleet", lambda _path: None)
    monkeypatch.setattr(start_cmd, "load_missions", lambda _config: {})
    monkeypatch.setattr("clotho_mission.fleet.release.release_fleet", fake_release)
    parser = argparse.ArgumentParser()
    start_cmd.register(parser.add_subparsers())
    args = parser.parse_args(
        [
            "start",
            "--fleet",
            str(tmp_path / "f.yaml"),
            "--l1-period",
            "17",
            "--roll-limit-deg",
            "45",
        ]
    )
    assert args.func(args) == 1  # nothing released
    # the flags given override what each vehicle reports; the damping is left to the vehicles
    assert seen["tuning"].overrides == {"l1_period": 17.0, "roll_limit": 45.0}
