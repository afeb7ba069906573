"""The Link layer: connection strings, MAVLink 2, demultiplexing by source, signing."""

from __future__ import annotations

import socket
import threading

import pytest
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import LinkError
from clotho_mission.mavlink.link import SigningConfig, open_link

KEY = bytes(range(32))


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize(
    "bad",
    [
        "http://example.com",
        "ftp:1.2.3.4:5",
        "",
        "udpout:nohostport",
        "/dev/does-not-exist,115200",
        "tcp:127.0.0.1:1",
    ],
)
def test_bad_connection_strings_are_link_errors(bad):
    with pytest.raises(LinkError):
        open_link(bad, heartbeat_interval_s=None)


def test_signing_config_checks_the_key(tmp_path):
    with pytest.raises(ValueError):
        SigningConfig(key=b"short")
    (tmp_path / "hex.key").write_text(KEY.hex() + "\n")
    (tmp_path / "raw.key").write_bytes(KEY)
    assert SigningConfig.from_key_file(tmp_path / "hex.key").key == KEY
    assert SigningConfig.from_key_file(tmp_path / "raw.key").key == KEY
    (tmp_path / "bad.key").write_text("not a key")
    with pytest.raises(ValueError, match="32 raw bytes or 64 hexadecimal"):
        SigningConfig.from_key_file(tmp_path / "bad.key")


def link_pair(vehicle_signing=None, ground_signing=None, vehicle_sysid=1):
    """A 'vehicle' link (udpin) and a ground link (udpout) talking over loopback."""
    port = free_udp_port()
    vehicle = open_link(
        f"udpin:127.0.0.1:{port}",
        source_system=vehicle_sysid,
        source_component=1,
        signing=vehicle_signing,
        heartbeat_interval_s=None,
    )
    ground = open_link(
        f"udpout:127.0.0.1:{port}", signing=ground_signing, heartbeat_interval_s=0.05
    )
    return vehicle, ground


def test_messages_are_mavlink2_and_demultiplexed_by_source():
    vehicle, ground = link_pair(vehicle_sysid=3)
    with vehicle, ground:
        hb = vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=2.0)
        assert hb is not None and hb.get_msgbuf()[0] == 0xFD  # a MAVLink 2 frame on the wire
        vehicle.send_mission_ack(255, 190, mavlink.MAV_MISSION_ACCEPTED)
        # the ground sees it only under the vehicle's own (sysid, compid)
        assert (
            ground.recv(["MISSION_ACK"], source_system=4, source_component=1, timeout_s=0.3) is None
        )
        ack = ground.recv(["MISSION_ACK"], source_system=3, source_component=1, timeout_s=2.0)
        assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED


def test_messages_addressed_to_another_ground_station_are_dropped():
    vehicle, ground = link_pair()
    with vehicle, ground:
        assert vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=2.0)
        vehicle.send_mission_ack(254, 190, mavlink.MAV_MISSION_ACCEPTED)  # another GCS
        vehicle.send_mission_ack(255, 191, mavlink.MAV_MISSION_ACCEPTED)  # another component
        vehicle.send_mission_ack(0, 0, mavlink.MAV_MISSION_DENIED)  # broadcast: ours
        ack = ground.recv(["MISSION_ACK"], source_system=1, source_component=1, timeout_s=2.0)
        assert ack is not None and ack.type == mavlink.MAV_MISSION_DENIED
        assert ground.stats().foreign_target == 2


def test_signed_link_accepts_signed_and_refuses_unsigned_messages():
    vehicle, ground = link_pair(
        vehicle_signing=SigningConfig(KEY), ground_signing=SigningConfig(KEY)
    )
    with vehicle, ground:
        assert vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=2.0)
        assert vehicle.signing_counters["goodsig"] > 0
    # unsigned ground -> signing vehicle: nothing gets through
    vehicle, ground = link_pair(vehicle_signing=SigningConfig(KEY))
    with vehicle, ground:
        assert (
            vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=0.5)
            is None
        )
        assert vehicle.stats().bad_data > 0
    # ... unless the vehicle allows unsigned messages
    vehicle, ground = link_pair(vehicle_signing=SigningConfig(KEY, allow_unsigned=True))
    with vehicle, ground:
        assert vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=2.0)
    # a wrong key is refused too
    vehicle, ground = link_pair(
        vehicle_signing=SigningConfig(KEY), ground_signing=SigningConfig(bytes(32))
    )
    with vehicle, ground:
        assert (
            vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=0.5)
            is None
        )


def test_recv_is_safe_from_many_threads():
    vehicle, ground = link_pair()
    with vehicle, ground:
        assert vehicle.recv(["HEARTBEAT"], source_system=255, source_component=190, timeout_s=2.0)
        got: list[int] = []

        def reader():
            while (
                m := ground.recv(
                    ["MISSION_REQUEST_INT"], source_system=1, source_component=1, timeout_s=0.5
                )
            ) is not None:
                got.append(m.seq)

        threads = [threading.Thread(target=reader) for _ in range(3)]
        for t in threads:
            t.start()
        for seq in range(60):
            vehicle.send_mission_request_int(255, 190, seq)
        for t in threads:
            t.join()
        assert sorted(got) == list(range(60))  # each message delivered exactly once


def test_tcp_client_link_speaks_mavlink2_heartbeats():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    with server, open_link(f"tcp:127.0.0.1:{port}", heartbeat_interval_s=0.05):
        conn, _ = server.accept()
        with conn:
            conn.settimeout(2.0)
            data = conn.recv(1024)
            msgs = mavlink.MAVLink(None).parse_buffer(data) or []
    assert data[0] == 0xFD
    assert msgs and msgs[0].get_type() == "HEARTBEAT" and msgs[0].get_srcSystem() == 255
    assert msgs[0].get_srcComponent() == 190 and msgs[0].type == mavlink.MAV_TYPE_GCS


def test_an_unread_stream_does_not_push_the_awaited_message_off_the_inbox():
    """A source's unread messages are kept per type: 2000 ATTITUDE (40 s at 50 Hz, nobody reads
    them) after one MISSION_ITEM_REACHED leave it there (one queue of 512 for every type lost it
    after 10 s); a read over several types takes the oldest by arrival; a condition skips."""
    from clotho_mission.mavlink.inbox import Inbox

    class Msg:
        def __init__(self, mtype: str, value: int):
            self.mtype, self.value = mtype, value

        def get_type(self) -> str:
            return self.mtype

    box = Inbox(per_type=512)
    box.put(Msg("MISSION_ITEM_REACHED", 7))
    for k in range(2000):
        box.put(Msg("ATTITUDE", k))
    box.put(Msg("COMMAND_ACK", 1))
    box.put(Msg("MISSION_ITEM_REACHED", 8))
    got = box.take({"COMMAND_ACK", "MISSION_ITEM_REACHED"})
    assert (got.mtype, got.value) == ("MISSION_ITEM_REACHED", 7)
    got = box.take(["MISSION_ITEM_REACHED", "COMMAND_ACK"])
    assert (got.mtype, got.value) == ("COMMAND_ACK", 1)
    assert box.take(["MISSION_ITEM_REACHED"], lambda m: m.value == 9) is None
    assert box.take(["MISSION_ITEM_REACHED"]).value == 8
    assert box.take(["ATTITUDE"]).value == 2000 - 512  # the stream's own oldest fell off
    assert box.drain(["ATTITUDE"]) == 511 and box.take(["ATTITUDE"]) is None
    box.put(Msg("HEARTBEAT", 0))
    assert box.drain() == 1
