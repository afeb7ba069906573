"""The project's MissionClient against a real ArduPlane (SITL): upload, read back, rewrites.

ArduPlane rewrites a mission as it stores it (shared/reference/autopilot-sitl.md): item 0 becomes
the vehicle's own home, frame 6 (GLOBAL_RELATIVE_ALT_INT) comes back as 3, a DO item sent in frame
2 comes back in frame 0; everything else comes back exactly. The ArduPilot read-back rules must
accept exactly these and nothing else.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from clotho_mission.mavlink.mission_client import MissionClient, verify_mission
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_MISSION,
    Home,
    MissionItem,
    deg_to_e7,
)
from sitl_harness import HomeLocation, SitlInstance, sitl_fleet, speedup

HOME = HomeLocation(41.1155, 14.1781, 50.0, 90.0)
DEG_PER_M = 1.0 / 111_320.0


def _wp(seq: int, north_m: float, east_m: float, alt_m: float = 100.0) -> MissionItem:
    lat = HOME.lat_deg + north_m * DEG_PER_M
    lon = HOME.lon_deg + east_m * DEG_PER_M / math.cos(math.radians(HOME.lat_deg))
    return MissionItem(
        seq=seq,
        frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=CMD_NAV_WAYPOINT,
        x=deg_to_e7(lat),
        y=deg_to_e7(lon),
        z=alt_m,
    )


def small_mission() -> tuple[MissionItem, ...]:
    """Home (deliberately 1.1 km off the vehicle's), takeoff, speed change, 3 waypoints, hold."""
    far_home = Home(HOME.lat_deg + 0.01, HOME.lon_deg, 999.0).as_item()
    takeoff = MissionItem(
        seq=1,
        frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=CMD_NAV_TAKEOFF,
        param1=12.0,
        x=deg_to_e7(HOME.lat_deg),
        y=deg_to_e7(HOME.lon_deg),
        z=40.0,
    )
    speed = MissionItem(
        seq=2, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param1=0.0, param2=18.5, param3=-1
    )
    wps = [_wp(3, 0, 600), _wp(4, 400, 900, 110.5), _wp(5, 800, 600, 95.25)]
    hold = replace(_wp(6, 800, 0), command=CMD_NAV_LOITER_UNLIM, param3=80.0)
    return (far_home, takeoff, speed, *wps, hold)


def long_mission(n: int) -> tuple[MissionItem, ...]:
    """``n`` items: home, takeoff, then waypoints on a lawnmower grid (100 m rows)."""
    items: list[MissionItem] = [
        Home(HOME.lat_deg, HOME.lon_deg, HOME.alt_m).as_item(),
        replace(small_mission()[1], seq=1),
    ]
    for seq in range(2, n):
        k = seq - 2
        row, col = divmod(k, 20)
        east = (col if row % 2 == 0 else 19 - col) * 50.0
        items.append(_wp(seq, 100.0 * row, east, 80.0 + (k % 7)))
    return tuple(items)


@pytest.fixture(scope="module")
def plane(arduplane: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[SitlInstance]:
    with sitl_fleet(arduplane, [HOME], tmp_path_factory.mktemp("sitl-mission"), 7) as fleet:
        yield fleet[0]


def _client(plane: SitlInstance) -> MissionClient:
    assert plane.control is not None
    return MissionClient(
        plane.control, plane.sysid, 1, vehicle_name=f"sitl{plane.index}", autopilot="ardupilot"
    )


def test_upload_right_after_boot_reads_back_with_ardupilot_rewrites(plane: SitlInstance) -> None:
    # The first upload follows the first heartbeat at once: ArduPlane may still answer NO_SPACE
    # ("Only 0 items are supported"), which the client must retry.
    sent = small_mission()
    client = _client(plane)
    report = client.upload(sent)
    received = client.download()

    assert len(received) == len(sent)
    assert verify_mission(sent, received, "ardupilot") == []
    # item 0 is the vehicle's home, not ours (0,0,0 before its GPS home is set)
    assert (received[0].x, received[0].y) != (sent[0].x, sent[0].y)
    home_ok = (received[0].x, received[0].y) == (0, 0) or (
        abs(received[0].lat_deg - HOME.lat_deg) < 1e-4
        and abs(received[0].lon_deg - HOME.lon_deg) < 1e-4
    )
    assert home_ok, f"item 0 is neither unset nor the vehicle's home: {received[0]}"
    for s, r in zip(sent[1:], received[1:], strict=True):
        if s.command == CMD_DO_CHANGE_SPEED:
            assert (s.frame, r.frame) == (FRAME_MISSION, 0)  # DO items: frame 2 -> 0
        else:
            assert (s.frame, r.frame) == (FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_RELATIVE_ALT)
        assert (r.command, r.x, r.y) == (s.command, s.x, s.y)
    # the exact comparison sees those rewrites: the ArduPilot rules are not a blanket pass
    generic = verify_mission(sent, received, "generic")
    assert {d.field for d in generic} >= {"frame"}
    print(
        f"\nSITL small mission: {len(sent)} items in {report.seconds:.2f} s, {report.retries} retries"
    )


def test_verification_against_the_vehicle_catches_a_changed_item(plane: SitlInstance) -> None:
    sent = small_mission()
    client = _client(plane)
    client.upload(sent)
    received = client.download()
    altered = list(sent)
    altered[4] = replace(altered[4], z=altered[4].z + 1.0)
    differences = verify_mission(altered, received, "ardupilot")
    assert [(d.seq, d.field) for d in differences] == [(4, "z")]


def test_300_items_upload_and_verify(plane: SitlInstance) -> None:
    sent = long_mission(300)
    client = _client(plane)
    start = time.monotonic()
    report = client.upload_verified(sent)
    total = time.monotonic() - start
    received = client.download()
    assert len(received) == 300
    assert verify_mission(sent, received, "ardupilot") == []
    print(
        f"\nSITL 300 items: upload {report.seconds:.2f} s ({300 / report.seconds:.0f} items/s), "
        f"upload+verify {total:.2f} s, retries {report.retries}, speedup x{speedup()}"
    )
