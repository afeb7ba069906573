"""Vehicle truth at `upload` and `start`, against real vehicle-side peers.

Simulated vehicles (MAVSDK's ParamServer behind MissionRawServer, in child processes) answer
parameter and home requests with ArduPlane SITL's values unless a test changes them; a small
pymavlink vehicle here covers what MAVSDK cannot: ArduPilot's integer encoding and MAVLink 2
signing with another key, or refusing unsigned commands.
"""

from __future__ import annotations

import json
import os
import select
import socket
import threading
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from clotho_mission.cli.main import main  # noqa: E402
from clotho_mission.cli.signing_cmd import signing_timestamp  # noqa: E402
from clotho_mission.fleet.clock import SystemClock  # noqa: E402
from clotho_mission.fleet.config import parse_fleet  # noqa: E402
from clotho_mission.fleet.links import LinkPool, confirm_target  # noqa: E402
from clotho_mission.fleet.runner import upload_fleet  # noqa: E402
from clotho_mission.fleet.truth import Tuning, read_vehicle_truth, release_model  # noqa: E402
from clotho_mission.flight.release_model import PursuitModel  # noqa: E402
from clotho_mission.formats.waypoints import write_waypoints  # noqa: E402
from clotho_mission.mavlink.sim import SimulatedFleet  # noqa: E402
from clotho_mission.mission.items import MissionItem  # noqa: E402
from test_fleet_runner import fleet_config, make_mission, same_mission  # noqa: E402

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(50, 82))


def fast_mission(lat_deg: float, speed_ms: float) -> tuple[MissionItem, ...]:
    """make_mission with a DO_CHANGE_SPEED (airspeed) after the takeoff."""
    base = list(make_mission(20, lat_deg))
    base.insert(2, MissionItem(0, 2, 178, param1=0.0, param2=speed_ms, param3=-1.0))
    return tuple(it.with_seq(i) for i, it in enumerate(base))


def home_of(items) -> list[float]:
    return [items[0].lat_deg, items[0].lon_deg, items[0].z]


def test_upload_refuses_by_name_a_too_fast_plan_and_a_foreign_home_and_the_rest_verify(
    tmp_path: Path, capsys
):
    missions = {f"uav{i}": fast_mission(41.0 + 0.1 * i, 25.0) for i in (1, 2, 3)}
    away = home_of(missions["uav2"])
    away[0] += 40 / 111_195  # 40 m north of the plan's home
    params = {1: {"AIRSPEED_MAX": 20.0}}
    homes = {1: home_of(missions["uav1"]), 2: away, 3: home_of(missions["uav3"])}
    with SimulatedFleet.start(sysids=[1, 2, 3], params=params, homes=homes) as sim:
        lines = ["vehicles:"]
        for v in sim.vehicles:
            write_waypoints(tmp_path / f"uav{v.sysid}.waypoints", missions[f"uav{v.sysid}"])
            lines.append(
                f"  uav{v.sysid}: {{connection: '{v.connection}', sysid: {v.sysid}, "
                f"mission: uav{v.sysid}.waypoints}}"
            )
        lines.append("link: {timeout_s: 0.3, retries: 3}")
        (tmp_path / "fleet.yaml").write_text("\n".join(lines) + "\n")
        status = main(["upload", "--fleet", str(tmp_path / "fleet.yaml"), "--json"])
        states = [v.state() for v in sim.vehicles]
    report = {v["id"]: v for v in json.loads(capsys.readouterr().out)["vehicles"]}
    assert status == 1
    slow, moved, fine = report["uav1"], report["uav2"], report["uav3"]
    assert not slow["verified"] and not slow["incomplete_on_board"]
    assert slow["error"].startswith("refused before upload (nothing sent): AIRSPEED_MAX = 20 but")
    assert "DO_CHANGE_SPEED (item 2) commands 25 m/s, above the vehicle's range" in slow["error"]
    assert not moved["verified"] and "HOME_POSITION is 41.2003" in moved["error"]
    assert "the plan's home 41.2000000" in moved["error"] and "40.0 m away" in moved["error"]
    assert fine["verified"] and fine["error"] is None
    assert states[0].uploads == 0 and states[1].uploads == 0  # nothing reached them
    assert same_mission(states[2].items, missions["uav3"])
    assert "NAVL1_PERIOD = 15" in " ".join(fine["notes"])


def test_a_vehicle_reporting_no_home_is_refused(tmp_path: Path):
    with SimulatedFleet.start(sysids=[9]) as sim:  # no home given: as before a GPS fix
        v = sim.vehicles[0]
        config = fleet_config(tmp_path, {"uav9": {"connection": v.connection, "sysid": 9}})
        [result] = upload_fleet(config, {"uav9": make_mission(15, 41.5)})
        assert v.state().uploads == 0
    assert not result.verified
    assert "reports no HOME_POSITION (home not set yet: no GPS fix?)" in (result.error or "")


def rtl_mission(lat_deg: float) -> tuple[MissionItem, ...]:
    """make_mission ending in NAV_RETURN_TO_LAUNCH (frame 2, as mission/build writes it)."""
    base = make_mission(12, lat_deg)
    return (*base, MissionItem(len(base), 2, 20))


def test_upload_refuses_by_name_a_vehicle_whose_rtl_altitude_is_not_the_plans(tmp_path: Path):
    # the plan clears the way home at RTL_ALTITUDE 100 m (ArduPlane's default); a vehicle set to
    # 160 m would fly home 60 m above it, through other aircraft's layers
    missions = {f"uav{i}": rtl_mission(41.0 + 0.1 * i) for i in (1, 2)}
    params = {1: {"RTL_ALTITUDE": 160.0}}
    homes = {i: home_of(missions[f"uav{i}"]) for i in (1, 2)}
    with SimulatedFleet.start(sysids=[1, 2], params=params, homes=homes) as sim:
        config = fleet_config(
            tmp_path, {f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid}
                       for v in sim.vehicles},
        )  # fmt: skip
        results = {r.id: r for r in upload_fleet(config, missions)}
        states = [v.state() for v in sim.vehicles]
    high, fine = results["uav1"], results["uav2"]
    assert not high.verified and states[0].uploads == 0  # nothing sent to it
    assert "RTL_ALTITUDE = 160 but the plan's RTL (item 12)" in (high.error or ""), high.error
    assert "it would fly home at 160 m" in (high.error or "")
    assert fine.verified, fine.error
    assert same_mission(states[1].items, missions["uav2"])


def test_start_feeds_each_vehicles_own_tuning_to_the_release_model_and_flags_override(
    tmp_path: Path,
):
    params = {5: {"NAVL1_PERIOD": 18.0, "NAVL1_DAMPING": 0.875, "ROLL_LIMIT_DEG": 40.0}}
    with SimulatedFleet.start(sysids=[5], params=params) as sim:
        v = sim.vehicles[0]
        config = fleet_config(tmp_path, {"uav5": {"connection": v.connection, "sysid": 5}})
        clock = SystemClock()
        with LinkPool(config, clock=clock) as pool:
            link = pool.get(v.connection)
            vehicle = config.vehicles[0]
            peer = confirm_target(link, vehicle, 3.0, clock)
            own = release_model(PursuitModel(), link, vehicle, peer, None, clock)
            flagged = release_model(
                PursuitModel(), link, vehicle, peer, None, clock, Tuning({"l1_period": 12.0})
            )
    assert (own.l1_period_s, own.l1_damping, own.bank_max_deg) == (18.0, 0.875, 40.0)
    assert (flagged.l1_period_s, flagged.l1_damping, flagged.bank_max_deg) == (12.0, 0.875, 40.0)


# ---- a pymavlink vehicle: ArduPilot's encoding and signing ------------------------------------


class PymavlinkVehicle:
    """ArduPilot-like heartbeats at 5 Hz to whoever sent last; answers PARAM_REQUEST_READ as
    ArduPilot does (integers cast to float) and HOME_POSITION requests. ``key``: signs with it;
    ``refuse_unsigned``: ignores what is not signed with it."""

    PARAMS = {"WP_RADIUS": (50.0, mavlink.MAV_PARAM_TYPE_INT16), "NAVL1_PERIOD": (15.0, 9)}

    def __init__(self, sysid: int, *, key: bytes | None = None, refuse_unsigned: bool = False):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = signing_timestamp(time.time())
            if not refuse_unsigned:
                self.mav.signing.allow_unsigned_callback = lambda _mav, _msgid: True
        self.peer: tuple[str, int] | None = None
        self.answered = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _send(self, msg) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.mav), self.peer)

    def _run(self) -> None:
        next_beat = 0.0
        while not self._stop.is_set():
            if self.peer is not None and time.monotonic() >= next_beat:
                next_beat = time.monotonic() + 0.2
                self._send(
                    mavlink.MAVLink_heartbeat_message(
                        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3
                    )
                )
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            data, self.peer = self.sock.recvfrom(65535)
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "PARAM_REQUEST_READ" and msg.param_id in self.PARAMS:
                    value, kind = self.PARAMS[msg.param_id]
                    self.answered += 1
                    self._send(
                        mavlink.MAVLink_param_value_message(
                            msg.param_id.encode(), value, kind, 2, 0
                        )
                    )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


def signed_config(tmp_path: Path, port: int, *, key: bytes | None):
    raw: dict = {
        "plan": "plan.json",
        "vehicles": {"uav7": {"connection": f"udpout:127.0.0.1:{port}", "sysid": 7}},
        "link": {"timeout_s": 0.3, "retries": 2},
    }
    (tmp_path / "plan.json").write_text("{}")
    if key is not None:
        (tmp_path / "fleet.key").write_bytes(key)
        raw["signing"] = {"key_file": "fleet.key"}
    return parse_fleet(raw, tmp_path / "fleet.yaml")


def test_arduplane_integer_parameters_are_read_as_it_sends_them(tmp_path: Path):
    vehicle = PymavlinkVehicle(7)
    try:
        config = signed_config(tmp_path, vehicle.port, key=None)
        clock = SystemClock()
        with LinkPool(config, clock=clock) as pool:
            link = pool.get(config.vehicles[0].connection)
            peer = confirm_target(link, config.vehicles[0], 3.0, clock)
            truth = read_vehicle_truth(
                link,
                config.vehicles[0],
                peer,
                "ardupilot",
                clock,
                ("wp_radius", "l1_period"),
                with_home=False,
            )
    finally:
        vehicle.close()
    assert peer.autopilot_name == "ardupilot"
    assert truth.params == {"WP_RADIUS": 50.0, "NAVL1_PERIOD": 15.0}


def test_a_vehicle_signing_with_another_key_is_named_as_such(tmp_path: Path):
    vehicle = PymavlinkVehicle(7, key=OTHER_KEY)
    try:
        config = signed_config(tmp_path, vehicle.port, key=KEY)
        [result] = upload_fleet(config, {"uav7": make_mission(10, 41.0)}, heartbeat_timeout_s=1.0)
    finally:
        vehicle.close()
    assert not result.verified and not result.incomplete_on_board
    assert "system 7 component 1 answers with signatures from another key" in (result.error or "")
    assert "is the vehicle on" not in (result.error or "")


def test_a_vehicle_ignoring_unsigned_commands_is_named_as_such(tmp_path: Path):
    vehicle = PymavlinkVehicle(7, key=KEY, refuse_unsigned=True)
    try:
        config = signed_config(tmp_path, vehicle.port, key=None)  # the fleet does not sign
        [result] = upload_fleet(config, {"uav7": make_mission(10, 41.0)}, heartbeat_timeout_s=2.0)
    finally:
        vehicle.close()
    assert vehicle.answered == 0  # it heard our requests and ignored every one
    assert not result.verified and not result.incomplete_on_board
    assert "its messages are signed" in (result.error or "")
    assert "it ignores unsigned commands" in (result.error or "")


def test_start_refuses_to_time_a_vehicle_that_reports_no_tuning_unless_flags_give_it(tmp_path):
    import pytest

    from clotho_mission.errors import MissionError
    from clotho_mission.fleet.truth import VehicleTruth

    config = fleet_config(tmp_path, {"uav1": {"connection": "udpout:127.0.0.1:9", "sysid": 1}})
    silent = Tuning(source=lambda *args, **kwargs: VehicleTruth({}))
    with pytest.raises(MissionError) as err:
        release_model(PursuitModel(), None, config.vehicles[0], None, None, SystemClock(), silent)
    assert str(err.value) == (
        "uav1: did not report NAVL1_PERIOD (--l1-period), NAVL1_DAMPING (--l1-damping), "
        "ROLL_LIMIT_DEG / LIM_ROLL_CD (--roll-limit-deg), which the timed release's model needs; "
        "give the flag, or `start --simultaneous`"
    )
    given = {"l1_period": 17.0, "l1_damping": 0.75, "roll_limit": 45.0}
    model = release_model(
        PursuitModel(),
        None,
        config.vehicles[0],
        None,
        None,
        SystemClock(),
        Tuning(given, silent.source),
    )
    assert (model.l1_period_s, model.l1_damping, model.bank_max_deg) == (17.0, 0.75, 45.0)
