"""The ENU frame: exact round trips and the right scale and orientation."""

from __future__ import annotations

import pickle
import threading

import numpy as np
import pytest

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario.model import Origin

CAMPANIA = Origin(41.1155, 14.1781, 50.0)


@pytest.mark.parametrize(
    "origin",
    [CAMPANIA, Origin(0.0, 0.0, 0.0), Origin(-33.9, 151.2, 10.0), Origin(78.2, 15.6, 400.0)],
)
def test_round_trip_is_below_a_millimetre_within_100_km(origin: Origin) -> None:
    rng = np.random.default_rng(7)
    east = rng.uniform(-100_000, 100_000, 2000)
    north = rng.uniform(-100_000, 100_000, 2000)
    keep = np.hypot(east, north) <= 100_000
    east, north = east[keep], north[keep]
    up = rng.uniform(-100, 3000, east.size)
    frame = EnuFrame(origin)
    lat, lon, alt = frame.to_geodetic(east, north, up)
    e2, n2, u2 = frame.to_enu(lat, lon, alt)
    err = np.sqrt((e2 - east) ** 2 + (n2 - north) ** 2 + (u2 - up) ** 2)
    assert err.max() < 1e-3
    # and the other way round, from geodetic degrees
    lat3, lon3, alt3 = frame.to_geodetic(*frame.to_enu(lat, lon, alt))
    assert np.abs(lat3 - lat).max() < 1e-10 and np.abs(lon3 - lon).max() < 1e-10


def test_origin_maps_to_zero() -> None:
    e, n, u = EnuFrame(CAMPANIA).point_to_enu(CAMPANIA.lat_deg, CAMPANIA.lon_deg, CAMPANIA.alt_m)
    assert abs(e) < 1e-9 and abs(n) < 1e-9 and abs(u) < 1e-9


def test_one_arc_minute_of_latitude_is_about_a_nautical_mile_north() -> None:
    e, n, _ = EnuFrame(CAMPANIA).point_to_enu(CAMPANIA.lat_deg + 1 / 60, CAMPANIA.lon_deg, 50.0)
    assert abs(e) < 1e-6
    assert n == pytest.approx(1852.0, rel=0.005)


def test_one_arc_minute_of_longitude_is_east_and_shrinks_with_cos_latitude() -> None:
    e, n, _ = EnuFrame(CAMPANIA).point_to_enu(CAMPANIA.lat_deg, CAMPANIA.lon_deg + 1 / 60, 50.0)
    assert e == pytest.approx(1852.0 * np.cos(np.radians(CAMPANIA.lat_deg)), rel=0.005)
    assert abs(n) < 1.0  # the parallel curves away from the east axis by well under a metre


def test_up_is_height_above_the_origin() -> None:
    e, n, u = EnuFrame(CAMPANIA).point_to_enu(CAMPANIA.lat_deg, CAMPANIA.lon_deg, 150.0)
    assert u == pytest.approx(100.0, abs=1e-6) and abs(e) < 1e-6 and abs(n) < 1e-6


def test_conversions_are_vectorised_and_keep_shape() -> None:
    frame = EnuFrame(CAMPANIA)
    east = np.linspace(-5000, 5000, 12).reshape(3, 4)
    lat, lon, alt = frame.to_geodetic(east, 0.0)
    assert lat.shape == lon.shape == alt.shape == (3, 4)
    e, n, _ = frame.to_enu(lat, lon, alt)
    assert np.allclose(e, east, atol=1e-6) and np.allclose(n, 0.0, atol=1e-6)
    scalar = frame.to_enu(41.2, 14.2)
    assert scalar[0].shape == ()


def test_frame_pickles_and_works_from_other_threads() -> None:
    frame = pickle.loads(pickle.dumps(EnuFrame(CAMPANIA)))
    assert frame == EnuFrame(CAMPANIA)
    results: list[tuple[float, float, float]] = []
    threads = [
        threading.Thread(target=lambda: results.append(frame.point_to_geodetic(1000.0, 2000.0)))
        for _ in range(4)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 4 and len(set(results)) == 1


def test_plane_is_the_exact_horizontal_inverse_of_to_geodetic_at_up_zero() -> None:
    frame = EnuFrame(CAMPANIA)
    rng = np.random.default_rng(3)
    east = rng.uniform(-100_000, 100_000, 500)
    north = rng.uniform(-100_000, 100_000, 500)
    lat, lon, _ = frame.to_geodetic(east, north, 0.0)
    e2, n2 = frame.to_plane(lat, lon)
    assert np.hypot(e2 - east, n2 - north).max() < 1e-6
    # converting at the origin's height instead would be metres off at 100 km
    e3, n3, _ = frame.to_enu(lat, lon, CAMPANIA.alt_m)
    assert np.hypot(e3 - east, n3 - north).max() > 1.0
    assert frame.point_to_plane(CAMPANIA.lat_deg, CAMPANIA.lon_deg) == pytest.approx(
        (0.0, 0.0), abs=1e-9
    )
