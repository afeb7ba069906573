"""Mission protocol against a real, independent vehicle-side implementation: MAVSDK's
MissionRawServer, hosted in child processes (clotho_mission.mavlink.sim)."""

from __future__ import annotations

import threading
import time

import pytest
from tests.sim.missions import make_mission, wire_keys

from clotho_mission.errors import UploadError
from clotho_mission.mavlink.link import discover, open_link
from clotho_mission.mavlink.mission_client import MissionClient, verify_mission
from clotho_mission.mavlink.sim import LossyProxy, SimulatedFleet


@pytest.fixture
def fleet5():
    with SimulatedFleet.start(5) as fleet:
        yield fleet


def test_300_items_round_trip_exactly(fleet5):
    vehicle = fleet5.vehicles[0]
    items = make_mission(300)
    seen = []
    with open_link(vehicle.connection) as link:
        client = MissionClient(link, vehicle.sysid, vehicle.compid, vehicle_name="uav1")
        report = client.upload(items, progress=lambda sent, total: seen.append((sent, total)))
        back = client.download()
    assert report.items == 300 and report.acknowledged
    assert seen[-1] == (300, 300) and [s for s, _ in seen] == sorted(s for s, _ in seen)
    # what the vehicle stored (MAVSDK's own callback) and what we read back are what we sent
    assert wire_keys(vehicle.stored_mission()) == wire_keys(items)
    assert wire_keys(back) == wire_keys(items)
    assert verify_mission(items, back, "generic") == []


def test_heartbeat_discovery_finds_the_vehicle_and_its_system_id(fleet5):
    vehicle = fleet5.vehicles[3]
    with open_link(vehicle.connection) as link:
        found = discover(link, timeout_s=3.0, expect=1)
    assert found == [(vehicle.sysid, vehicle.compid, "generic")]
    assert vehicle.sysid == 4


def test_five_vehicles_in_parallel_each_get_their_own_mission(fleet5):
    missions = {v.sysid: make_mission(120 + 10 * v.sysid, seed=v.sysid) for v in fleet5.vehicles}
    errors: list[BaseException] = []

    def run(vehicle):
        try:
            with open_link(vehicle.connection) as link:
                client = MissionClient(
                    link, vehicle.sysid, vehicle.compid, vehicle_name=f"uav{vehicle.sysid}"
                )
                client.upload_verified(missions[vehicle.sysid])
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(v,)) for v in fleet5.vehicles]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    assert errors == []
    for v in fleet5.vehicles:
        assert wire_keys(v.stored_mission()) == wire_keys(missions[v.sysid])


def test_mission_never_reaches_the_wrong_vehicle():
    """Two vehicles behind one UDP port (a shared channel: each hears all traffic), one Link,
    two clients uploading different missions at the same time."""
    with (
        SimulatedFleet.start(sysids=[1, 2]) as fleet,
        LossyProxy([v.port for v in fleet.vehicles], record=True) as router,
    ):
        a, b = fleet.vehicles
        mission = {1: make_mission(150, seed=1), 2: make_mission(90, seed=2)}
        with open_link(router.connection) as link:
            assert sorted(discover(link, 3.0, expect=2)) == [(1, 1, "generic"), (2, 1, "generic")]
            clients = {
                v.sysid: MissionClient(link, v.sysid, v.compid, vehicle_name=f"uav{v.sysid}")
                for v in (a, b)
            }
            errors: list[BaseException] = []

            def run(sysid):
                try:
                    clients[sysid].upload_verified(mission[sysid])
                except BaseException as exc:
                    errors.append(exc)

            threads = [threading.Thread(target=run, args=(s,)) for s in (1, 2)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(timeout=30)
            assert errors == []
        assert wire_keys(a.stored_mission()) == wire_keys(mission[1])
        assert wire_keys(b.stored_mission()) == wire_keys(mission[2])
        # every mission message we sent named its vehicle: count items per target
        from pymavlink.dialects.v20 import common

        parser = common.MAVLink(None)
        targets: dict[int, int] = {}
        for datagram in router.ground_datagrams:
            for msg in parser.parse_buffer(datagram) or []:
                if msg.get_type() == "MISSION_ITEM_INT":
                    assert msg.target_component == 1
                    targets[msg.target_system] = targets.get(msg.target_system, 0) + 1
        assert set(targets) == {1, 2} and targets[1] >= 150 and targets[2] >= 90


def test_vehicle_silent_mid_upload_fails_with_timeout_naming_it():
    with SimulatedFleet.start(1) as fleet:
        vehicle = fleet.vehicles[0]
        vehicle.silence(after_items=40)
        with open_link(vehicle.connection) as link:
            client = MissionClient(
                link, vehicle.sysid, vehicle.compid, vehicle_name="uav2", timeout_s=0.2, retries=3
            )
            with pytest.raises(UploadError) as info:
                client.upload(make_mission(100))
    err = info.value
    assert err.vehicle == "uav2" and err.result == "TIMEOUT" and err.operation == "upload"
    assert "uav2 now holds an incomplete mission: do not fly it; re-run upload" in str(err)


def test_clear_and_set_current(fleet5):
    vehicle = fleet5.vehicles[1]
    with open_link(vehicle.connection) as link:
        client = MissionClient(link, vehicle.sysid, vehicle.compid, timeout_s=0.3)
        client.upload(make_mission(30))
        client.set_current(7)  # MAVSDK ignores the command: falls back to MISSION_SET_CURRENT
        # MAVSDK confirms on the wire before its own callback has run: give the callback a moment
        deadline = time.monotonic() + 2.0
        while vehicle.state().current_seq != 7 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert vehicle.state().current_seq == 7
        client.clear()
        assert client.download() == ()
    assert vehicle.state().clears == 1


def test_empty_upload_is_sent_as_clear(fleet5):
    vehicle = fleet5.vehicles[2]
    with open_link(vehicle.connection) as link:
        client = MissionClient(link, vehicle.sysid, vehicle.compid)
        client.upload(make_mission(10))
        report = client.upload([])
        assert report.items == 0
        # the vehicle is still healthy (count = 0 would have wedged MAVSDK)
        client.upload(make_mission(12))
        assert len(client.download()) == 12
