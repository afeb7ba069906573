"""Uploads (kept small: at 30 % loss each lost datagram costs MAVSDK's 0.5 s re-request) through a lossy loopback proxy (drops, duplicates, reorders; seeded) to MAVSDK vehicles.

The rule: if upload() returns, the vehicle's stored mission is exactly what was sent. At 10 % loss
each way the upload must verify; at 30 % it may fail, but only clearly (UploadError)."""

from __future__ import annotations

import pytest
from tests.sim.missions import make_mission, wire_keys

from clotho_mission.errors import UploadError
from clotho_mission.mavlink.link import open_link
from clotho_mission.mavlink.mission_client import MissionClient
from clotho_mission.mavlink.sim import LossyProxy, SimulatedFleet


def lossy_upload(vehicle, items, loss, seed):
    with LossyProxy([vehicle.port], loss=loss, duplicate=0.05, reorder=0.05, seed=seed) as proxy:
        with open_link(proxy.connection) as link:
            client = MissionClient(
                link, vehicle.sysid, vehicle.compid, vehicle_name="uav1", item_timeout_s=0.1
            )
            try:
                report = client.upload_verified(items)
            except UploadError as exc:
                return None, exc, proxy.stats
    return report, None, proxy.stats


@pytest.fixture(scope="module")
def vehicle():
    with SimulatedFleet.start(1) as fleet:
        yield fleet.vehicles[0]


@pytest.mark.parametrize("seed", [1, 2])
def test_ten_percent_loss_verifies(vehicle, seed):
    items = make_mission(25, seed=seed)
    report, err, stats = lossy_upload(vehicle, items, 0.10, seed)
    assert err is None, err
    assert stats.dropped > 0 and stats.duplicated > 0
    assert wire_keys(vehicle.stored_mission()) == wire_keys(items)


@pytest.mark.parametrize("seed", [3])
def test_thirty_percent_loss_never_reports_false_success(vehicle, seed):
    items = make_mission(12, seed=seed)
    report, err, stats = lossy_upload(vehicle, items, 0.30, seed)
    assert stats.dropped > 0
    if err is None:
        assert wire_keys(vehicle.stored_mission()) == wire_keys(items)
    else:
        # a clear failure: named vehicle, reason, and the warning not to fly
        assert err.vehicle == "uav1" and err.result in {"TIMEOUT", "MISMATCH"}
        assert err.operation in {"upload", "verify"}
        assert "incomplete mission: do not fly it; re-run upload" in str(err)
