"""`start`: release from the hold at one moment, on an injected clock, against real peers."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from clotho_mission.cli.start_cmd import parse_utc
from clotho_mission.errors import InputError, MissionError
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.release import release_fleet, release_item, wait_until
from clotho_mission.fleet.runner import upload_fleet
from clotho_mission.mavlink.sim import SimulatedFleet
from clotho_mission.mission.items import MissionItem
from test_fleet_runner import fleet_config, make_mission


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


def test_start_at_a_moment_releases_every_vehicle_to_its_first_route_item(tmp_path: Path):
    with SimulatedFleet.start(sysids=[31, 32, 33]) as sim:
        vehicles = {
            f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid} for v in sim.vehicles
        }
        config = fleet_config(tmp_path, vehicles)
        missions = {
            name: VehicleMission(name, make_mission(20 + i, 41.0 + i), "ardupilot", "test")
            for i, name in enumerate(vehicles)
        }
        assert all(r.verified for r in upload_fleet(config, missions))
        clock = WallClock(1_800_000_000.0)
        at = clock.time() + 3600.0
        results = release_fleet(config, missions, at_utc_s=at, clock=clock)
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
        assert all(r.verified for r in upload_fleet(config, uploaded))
        # the plan for "stale" has changed since its upload: its mission on board is outdated
        planned = dict(
            uploaded, stale=VehicleMission("stale", make_mission(15, 45.0), "ardupilot", "t")
        )
        results = release_fleet(config, planned)
        current = [v.state().current_seq for v in sim.vehicles]
    by_id = {r.id: r for r in results}
    assert not by_id["stale"].acknowledged
    assert "the mission on board differs from the plan" in (by_id["stale"].error or "")
    assert not by_id["ready"].acknowledged
    assert (
        by_id["ready"].error == "not released: stale not ready (use --partial to release the rest)"
    )
    assert 3 not in current  # nobody was moved to the route
