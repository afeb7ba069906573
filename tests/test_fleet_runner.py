"""Fleet upload against real vehicle-side peers (MAVSDK MissionRawServer in child processes)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from clotho_mission.errors import UploadError
from clotho_mission.fleet.clock import ManualClock
from clotho_mission.fleet.config import FleetConfig, parse_fleet
from clotho_mission.fleet.retry import RetryPolicy, is_transient
from clotho_mission.fleet.runner import VehicleProgress, upload_fleet
from clotho_mission.mavlink.sim import SimulatedFleet
from clotho_mission.mission.items import MissionItem

FAST = {"timeout_s": 0.3, "retries": 3}


def make_mission(count: int, lat_deg: float) -> tuple[MissionItem, ...]:
    """home, takeoff, hold loiter, then waypoints (acceptance radius 2 m, so that the vehicle's
    WP_RADIUS does not replace it): distinct per vehicle through ``lat_deg``."""
    lat = int(lat_deg * 1e7)
    lon = 141781000
    items = [
        MissionItem(0, 0, 16, x=lat, y=lon, z=50.0),
        MissionItem(1, 3, 22, param1=10.0, z=40.0),
        MissionItem(2, 3, 17, param3=80.0, x=lat + 1000, y=lon, z=100.0),
    ]
    items += [
        MissionItem(i, 3, 16, param2=2.0, x=lat + 200 * i, y=lon + 150 * i, z=100.0 + i % 7)
        for i in range(3, count)
    ]
    return tuple(items)


def at_home(vehicle, mission) -> None:
    """Put a simulated vehicle's home where the mission's item 0 (the plan's home) says."""
    home = mission[0]
    vehicle.set_truth(home=[home.lat_deg, home.lon_deg, home.z])


def fleet_config(tmp_path: Path, vehicles: dict[str, dict]) -> FleetConfig:
    (tmp_path / "fleet_plan.json").write_text("{}")
    raw = {"plan": "fleet_plan.json", "vehicles": vehicles, "link": dict(FAST)}
    return parse_fleet(raw, tmp_path / "fleet.yaml")


def unused_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def same_mission(a, b) -> bool:
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def sim():
    with SimulatedFleet.start(sysids=[1, 2, 3, 4, 5]) as fleet:
        yield fleet


def test_every_vehicle_gets_its_own_mission_verified_in_parallel(sim, tmp_path):
    vehicles = {
        f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid} for v in sim.vehicles
    }
    missions = {
        f"uav{v.sysid}": make_mission(40 + 10 * v.sysid, 41.0 + 0.01 * v.sysid)
        for v in sim.vehicles
    }
    for v in sim.vehicles:
        at_home(v, missions[f"uav{v.sysid}"])
    events: list[VehicleProgress] = []
    results = upload_fleet(fleet_config(tmp_path, vehicles), missions, progress=events.append)
    assert [r.id for r in results] == list(vehicles)
    assert all(r.verified and r.error is None and not r.incomplete_on_board for r in results)
    for v in sim.vehicles:
        assert same_mission(v.stored_mission(), missions[f"uav{v.sysid}"])
    for r in results:
        assert r.items == len(missions[r.id]) and r.sysid == int(r.id[3:])
        phases = [e.phase for e in events if e.vehicle == r.id]
        assert phases[0] == "connecting" and phases[1] == "checking" and phases[-1] == "verified"
        assert {"uploading", "downloading", "verifying"} <= set(phases)
        uploaded = [e.done for e in events if e.vehicle == r.id and e.phase == "uploading"]
        assert uploaded == sorted(uploaded) and uploaded[-1] == r.items


def test_a_vehicle_that_is_not_there_fails_clearly_and_the_others_verify(sim, tmp_path):
    dead_port = unused_udp_port()
    vehicles = {
        "uav1": {"connection": sim.vehicles[0].connection, "sysid": 1},
        "ghost": {"connection": f"udpout:127.0.0.1:{dead_port}", "sysid": 9},
        "uav2": {"connection": sim.vehicles[1].connection, "sysid": 2},
    }
    missions = {name: make_mission(30, 42.0 + i) for i, name in enumerate(vehicles)}
    at_home(sim.vehicles[0], missions["uav1"])
    at_home(sim.vehicles[1], missions["uav2"])
    results = upload_fleet(fleet_config(tmp_path, vehicles), missions, heartbeat_timeout_s=1.0)
    by_id = {r.id: r for r in results}
    assert by_id["uav1"].verified and by_id["uav2"].verified
    ghost = by_id["ghost"]
    assert not ghost.verified
    assert ghost.error == (
        f"no heartbeat from system 9 component 1 on udpout:127.0.0.1:{dead_port} within 1 s; "
        "is the vehicle on, and the connection right?"
    )
    assert not ghost.incomplete_on_board  # nothing was sent to it
    assert same_mission(sim.vehicles[0].stored_mission(), missions["uav1"])


def test_wrong_sysid_names_what_was_heard(sim, tmp_path):
    vehicles = {"uav3": {"connection": sim.vehicles[2].connection, "sysid": 7}}
    results = upload_fleet(
        fleet_config(tmp_path, vehicles), {"uav3": make_mission(10, 43.0)}, heartbeat_timeout_s=1.5
    )
    assert not results[0].verified
    assert "no heartbeat from system 7 component 1" in (results[0].error or "")
    assert "(heard only system 3 component 1)" in (results[0].error or "")


def test_sysid_is_discovered_from_heartbeats_when_not_given(sim, tmp_path):
    vehicles = {"solo": {"connection": sim.vehicles[3].connection}}
    mission = make_mission(25, 44.0)
    at_home(sim.vehicles[3], mission)
    results = upload_fleet(fleet_config(tmp_path, vehicles), {"solo": mission})
    assert results[0].verified and results[0].sysid == 4
    assert same_mission(sim.vehicles[3].stored_mission(), mission)


def test_two_vehicles_behind_one_udp_port_get_their_own_missions(tmp_path):
    """Cross-talk (the MAVProxy #422 class of bug): one port, every datagram heard by both."""
    from sim.lossy_proxy import LossyProxy

    with SimulatedFleet.start(sysids=[11, 12]) as pair:
        with LossyProxy([v.port for v in pair.vehicles]) as radio:
            vehicles = {
                "left": {"connection": radio.connection, "sysid": 11},
                "right": {"connection": radio.connection, "sysid": 12},
            }
            missions = {"left": make_mission(60, 45.0), "right": make_mission(35, 46.0)}
            at_home(pair.vehicles[0], missions["left"])
            at_home(pair.vehicles[1], missions["right"])
            results = upload_fleet(fleet_config(tmp_path, vehicles), missions)
            assert all(r.verified for r in results), results
            left, right = (v.stored_mission() for v in pair.vehicles)
    assert same_mission(left, missions["left"])
    assert same_mission(right, missions["right"])


def test_vehicle_silent_mid_upload_is_reported_as_holding_an_incomplete_mission(tmp_path):
    with SimulatedFleet.start(sysids=[21, 22]) as pair:
        quiet, fine = pair.vehicles
        quiet.silence(after_items=15)
        vehicles = {
            "quiet": {"connection": quiet.connection, "sysid": 21},
            "fine": {"connection": fine.connection, "sysid": 22},
        }
        missions = {"quiet": make_mission(50, 47.0), "fine": make_mission(50, 48.0)}
        at_home(quiet, missions["quiet"])
        at_home(fine, missions["fine"])
        results = upload_fleet(
            fleet_config(tmp_path, vehicles), missions, policy=RetryPolicy(attempts=1)
        )
    by_id = {r.id: r for r in results}
    assert by_id["fine"].verified
    bad = by_id["quiet"]
    assert not bad.verified and bad.incomplete_on_board
    assert bad.error and bad.error.startswith("upload failed: TIMEOUT")
    assert "incomplete" not in bad.error  # said once, as the warning
    assert bad.warning == "quiet now holds an incomplete mission: do not fly it; re-run upload"


# ---- the retry policy (pure, on a manual clock) ------------------------------------------------


def test_retry_policy_backs_off_and_stops_after_its_attempts():
    clock = ManualClock()
    policy = RetryPolicy(attempts=4, initial_delay_s=0.5, backoff=2.0, max_delay_s=1.5)
    calls: list[int] = []
    told: list[tuple[int, float]] = []

    def always_times_out(attempt: int) -> None:
        calls.append(attempt)
        raise UploadError("uav1", "TIMEOUT", "upload")

    with pytest.raises(UploadError):
        policy.run(always_times_out, clock=clock, on_retry=lambda n, e, d: told.append((n, d)))
    assert calls == [1, 2, 3, 4]
    assert clock.sleeps == [0.5, 1.0, 1.5]
    assert told == [(2, 0.5), (3, 1.0), (4, 1.5)]


def test_retry_policy_does_not_repeat_final_vehicle_answers():
    clock = ManualClock()
    calls: list[int] = []

    def invalid(attempt: int) -> None:
        calls.append(attempt)
        raise UploadError("uav1", "INVALID_PARAM4", "upload")

    with pytest.raises(UploadError, match="INVALID_PARAM4"):
        RetryPolicy(attempts=5).run(invalid, clock=clock)
    assert calls == [1] and clock.sleeps == []
    assert is_transient(UploadError("u", "NO_SPACE", "upload"))
    assert not is_transient(UploadError("u", "UNSUPPORTED_FRAME", "upload"))


def test_retry_policy_returns_the_first_success():
    clock = ManualClock()

    def flaky(attempt: int) -> str:
        if attempt < 3:
            raise UploadError("uav1", "DENIED", "upload")
        return f"done on {attempt}"

    assert RetryPolicy(attempts=3, initial_delay_s=2).run(flaky, clock=clock) == "done on 3"
    assert clock.sleeps == [2, 4]
