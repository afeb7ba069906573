"""MAVLink 2 signing: outgoing signed, unsigned replies refused unless allowed, key sent only by
`signing setup` (to a small pymavlink vehicle that adopts the key and then signs)."""

from __future__ import annotations

import os
import select
import socket
import threading
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from clotho_mission.cli.signing_cmd import setup_signing, signing_timestamp  # noqa: E402
from clotho_mission.fleet.config import parse_fleet  # noqa: E402
from clotho_mission.fleet.runner import upload_fleet  # noqa: E402
from clotho_mission.mavlink.sim import SimulatedFleet  # noqa: E402
from test_fleet_runner import at_home, make_mission  # noqa: E402

KEY = bytes(range(100, 132))


class KeyLearningVehicle:
    """Heartbeats at 5 Hz to whoever sent last (udpin); adopts a SETUP_SIGNING key and signs."""

    def __init__(self, sysid: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        self.peer: tuple[str, int] | None = None
        self.keys: list[tuple[int, bytes]] = []  # (target_system, key) of every SETUP_SIGNING
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.peer is not None and now >= next_beat:
                next_beat = now + 0.2
                beat = mavlink.MAVLink_heartbeat_message(
                    1, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3
                )
                self.sock.sendto(beat.pack(self.mav), self.peer)
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if not ready:
                continue
            data, self.peer = self.sock.recvfrom(65535)
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "SETUP_SIGNING":
                    key = bytes(msg.secret_key)
                    self.keys.append((msg.target_system, key))
                    self.mav.signing.secret_key = key
                    self.mav.signing.sign_outgoing = True
                    self.mav.signing.timestamp = msg.initial_timestamp

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


def signed_fleet(tmp_path: Path, vehicles: dict, *, allow_unsigned: bool = False):
    (tmp_path / "fleet.key").write_bytes(KEY)
    (tmp_path / "plan.json").write_text("{}")
    raw = {
        "plan": "plan.json",
        "vehicles": vehicles,
        "link": {"timeout_s": 0.3, "retries": 3},
        "signing": {"key_file": "fleet.key", "allow_unsigned": allow_unsigned},
    }
    return parse_fleet(raw, tmp_path / "fleet.yaml")


def test_signing_setup_sends_the_key_to_each_vehicle_and_sees_signed_replies(tmp_path):
    a, b = KeyLearningVehicle(7), KeyLearningVehicle(8)
    try:
        config = signed_fleet(
            tmp_path,
            {
                "uav7": {"connection": f"udpout:127.0.0.1:{a.port}", "sysid": 7},
                "uav8": {"connection": f"udpout:127.0.0.1:{b.port}", "sysid": 8},
            },
        )
        statuses = setup_signing(config, reply_timeout_s=2.0)
    finally:
        a.close()
        b.close()
    assert [(s.id, s.sysid, s.key_sent, s.signed_reply) for s in statuses] == [
        ("uav7", 7, True, True),
        ("uav8", 8, True, True),
    ]
    assert a.keys == [(7, KEY)] and b.keys == [(8, KEY)]


def test_signing_timestamp_counts_10us_since_2015():
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.5) == 150_000


def test_signed_link_refuses_unsigned_replies_unless_allowed(tmp_path):
    """MAVSDK's simulated vehicles do not sign: a signed fleet must not accept their answers."""
    with SimulatedFleet.start(sysids=[51]) as sim:
        vehicle = sim.vehicles[0]
        vehicles = {"uav51": {"connection": vehicle.connection, "sysid": 51}}
        mission = {"uav51": make_mission(20, 41.5)}
        strict = upload_fleet(signed_fleet(tmp_path, vehicles), mission, heartbeat_timeout_s=1.0)
        assert not strict[0].verified
        # named as a vehicle that does not sign, not as one that is off
        assert "system 51 component 1 does not sign" in (strict[0].error or "")
        assert "signing setup" in (strict[0].error or "")
        assert vehicle.state().uploads == 0  # nothing reached the vehicle's mission store
        at_home(vehicle, mission["uav51"])
        lenient = upload_fleet(signed_fleet(tmp_path, vehicles, allow_unsigned=True), mission)
        assert lenient[0].verified, lenient
