"""The flying simulated vehicle on loopback: its MAVLink face against the project's ground side
(a different implementation), and the whole chain flown on paper case 3 (issue 9, item 4).

The vehicle side (:mod:`clotho_mission.mavlink.vehicle_mission`, :mod:`.sim_autopilot`) is written
apart from the ground client; each test drives it through real UDP datagrams with the project's
client, parameter reader and commands, through a lossy proxy where the protocol's recovery is
what is tested.
"""

from __future__ import annotations

import math
import time

import pytest

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mavlink.link import open_link
from clotho_mission.mavlink.lossy_proxy import LossyProxy
from clotho_mission.mavlink.mission_client import MissionClient
from clotho_mission.mavlink.params import read_home, read_params
from clotho_mission.mavlink.sim_autopilot import SimVehicleSpec
from clotho_mission.mavlink.sim_flight import FlyingFleet
from clotho_mission.mission.items import Home
from clotho_mission.scenario.model import Origin
from sim.missions import make_mission, wire_keys

HOME = Home(41.1155, 14.1781, 50.0)


@pytest.fixture
def fleet():
    frame = EnuFrame(Origin(HOME.lat_deg, HOME.lon_deg, HOME.alt_m))
    with FlyingFleet.start([SimVehicleSpec(7, HOME, 30.0)], frame, speedup=5.0) as f:
        yield f


def test_a_mission_uploaded_through_loss_is_stored_and_read_back_as_sent(fleet):
    """The ground client's verified upload (and its download) against the vehicle side, with
    10 % of the datagrams dropped and some duplicated or reordered both ways."""
    (vehicle,) = fleet.vehicles
    items = make_mission(120, seed=3)
    with LossyProxy([vehicle.port], loss=0.10, duplicate=0.05, reorder=0.05, seed=4) as proxy:
        with open_link(proxy.connection) as link:
            client = MissionClient(link, 7, 1, vehicle_name="sim", item_timeout_s=0.1)
            client.upload_verified(items)
            again = client.download()
    assert wire_keys(again) == wire_keys(items)
    assert wire_keys(fleet.autopilot.faces[0].store.items) == wire_keys(items)


def test_a_cleared_mission_reads_back_empty_and_a_new_one_replaces_it(fleet):
    (vehicle,) = fleet.vehicles
    with open_link(vehicle.connection) as link:
        client = MissionClient(link, 7, 1, vehicle_name="sim")
        client.upload(make_mission(30))
        client.clear()
        assert client.download() == ()
        client.upload(make_mission(12, seed=1))
        assert wire_keys(client.download()) == wire_keys(make_mission(12, seed=1))


def test_parameters_and_home_are_answered_as_arduplane_sitl_does(fleet):
    """By name, integers cast to float (ArduPilot's encoding), an unknown name unanswered."""
    (vehicle,) = fleet.vehicles
    with open_link(vehicle.connection) as link:
        peer = link.wait_heartbeat(source_system=7, timeout_s=5.0)
        assert peer is not None and peer.autopilot_name == "ardupilot"
        names = ["AIRSPEED_MIN", "AIRSPEED_MAX", "WP_RADIUS", "WP_LOITER_RAD", "NAVL1_PERIOD",
                 "ROLL_LIMIT_DEG", "NO_SUCH_PARAM"]  # fmt: skip
        got = read_params(link, 7, 1, names, timeout_s=0.3, retries=1)
        home = read_home(link, 7, 1, timeout_s=1.0)
    assert got == {"AIRSPEED_MIN": 10.0, "AIRSPEED_MAX": 30.0, "WP_RADIUS": 50.0,
                   "WP_LOITER_RAD": 80.0, "NAVL1_PERIOD": 15.0, "ROLL_LIMIT_DEG": 65.0}  # fmt: skip
    assert home is not None
    assert math.isclose(home.lat_deg, HOME.lat_deg, abs_tol=1e-7)
    assert math.isclose(home.alt_m, HOME.alt_m, abs_tol=1e-3)


def test_the_vehicle_clock_keeps_the_simulators_gps_time_at_its_rate():
    """Beside a simulator at x10: T0 and sleeps are vehicle seconds, link timeouts host seconds."""
    from clotho_mission.fleet.clock import ManualClock, VehicleClock

    host = ManualClock(wall_s=1_000.0, monotonic_s=50.0)
    clock = VehicleClock(10.0, host)
    assert clock.time() == 1_000.0  # not anchored yet: the host's wall clock
    clock.anchor(2_000_000.0)  # SYSTEM_TIME said so just now
    clock.sleep(30.0)  # thirty vehicle seconds ...
    assert host.sleeps == [3.0]  # ... are three host seconds
    assert clock.time() == pytest.approx(2_000_030.0)
    assert clock.monotonic() == host.monotonic() == 53.0


def test_the_wind_the_vehicle_sends_is_decoded_by_the_ground_side():
    """ArduPilot's WIND (id 168, ardupilotmega dialect, not in common) reaches the time-keeping
    telemetry and the timed release's observation as the wind the simulation flies (6 m/s from
    270: the air moves east); with the common dialect it was an UNKNOWN_168 and read as none."""
    from clotho_mission.fleet.clock import SystemClock
    from clotho_mission.fleet.keeping import read_telemetry
    from clotho_mission.fleet.release import read_global_position
    from clotho_mission.sim.wind import Wind

    frame = EnuFrame(Origin(HOME.lat_deg, HOME.lon_deg, HOME.alt_m))
    wind = Wind.constant(6.0, 270.0)
    with FlyingFleet.start([SimVehicleSpec(7, HOME, 30.0)], frame, wind, speedup=5.0) as f:
        (vehicle,) = f.vehicles
        with open_link(vehicle.connection) as link:
            first = link.recv(("WIND",), source_system=7, source_component=1, timeout_s=5.0)
            time.sleep(0.5)  # 2.5 vehicle seconds: WIND comes every second
            tel = read_telemetry(link, 7, 1, SystemClock())
            time.sleep(0.5)  # 2.5 vehicle seconds: WIND comes every second
            obs = read_global_position(link, 7, 1, SystemClock())
            # as `start` does it: the mission download just before the first observation
            # clears the link's queue, so the wind must be asked for, not found queued
            link.drain(source_system=7, source_component=1)
            asked = read_global_position(link, 7, 1, SystemClock())
    assert first is not None and first.get_type() == "WIND"
    assert tel.wind_speed_ms == pytest.approx(6.0, abs=0.01)
    assert tel.wind_from_deg == pytest.approx(270.0, abs=0.01)
    assert obs is not None and obs.wind == pytest.approx((6.0, 0.0), abs=0.01)
    assert asked is not None and asked.wind == pytest.approx((6.0, 0.0), abs=0.01)


def test_a_broadcast_from_one_vehicles_ground_side_reaches_the_others_as_sent():
    """As ArduPilot's routing forwards a message with target 0 (or none) on its other links and a
    fleet radio carries it: the daemons' shared-clock V2_EXTENSION from vehicle 1's side reaches
    vehicles 2 and 3's sides byte for byte (its sender's ids kept); a command addressed to
    vehicle 1 does not, nor does a heartbeat (ArduPilot forwards those its own way)."""
    frame = EnuFrame(Origin(HOME.lat_deg, HOME.lon_deg, HOME.alt_m))
    specs = [SimVehicleSpec(k, HOME, 30.0 * k) for k in (1, 2, 3)]
    with FlyingFleet.start(specs, frame, speedup=5.0) as f:
        links = [
            open_link(v.connection, source_component=191 + k) for k, v in enumerate(f.vehicles)
        ]
        try:
            for link, k in zip(links, (1, 2, 3), strict=True):  # each side has spoken
                assert link.wait_heartbeat(source_system=k, timeout_s=5.0) is not None
            links[0].send_v2_extension(0xC10C, b"clock")
            links[0].send_command_long(1, 1, 511, (33.0, 1e6))  # SET_MESSAGE_INTERVAL to 1
            got = [
                link.recv(("V2_EXTENSION",), source_system=255, source_component=191,
                          timeout_s=2.0)
                for link in links[1:]
            ]  # fmt: skip
            time.sleep(0.3)
            commands = [
                link.recv(("COMMAND_LONG", "HEARTBEAT"), source_system=255, source_component=191,
                          timeout_s=0)
                for link in links[1:]
            ]  # fmt: skip
        finally:
            for link in links:
                link.close()
    assert all(g is not None and bytes(g.payload[:5]) == b"clock" for g in got), got
    assert all(g.message_type == 0xC10C and g.target_system == 0 for g in got)
    assert commands == [None, None]
