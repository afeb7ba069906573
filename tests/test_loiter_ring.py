"""Loiters are occupied out to the radius ArduPlane circles them at, which grows with altitude.

ArduPlane circles ``radius x EAS2TAS^2`` (AP_L1_Control::loiter_radius, NAVL1_LIM_BANK 0), and
EAS2TAS^2 = 1 / sigma. The reference densities are ICAO's published standard atmosphere (Doc 7488:
1.1117 kg/m^3 at 1000 m, 1.0066 kg/m^3 at 2000 m, over 1.2250 at sea level), not this project's
ISA code; circle gaps are computed by hand.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.safety.loiter_ring import LoiterScaling, loiter_ring
from clotho_mission.safety.occupancy import (
    ALTITUDE_BAND_M,
    loiter_band_m,
    occupancy,
)
from clotho_mission.safety.separation import losses, pair_separation
from clotho_mission.scenario.model import Origin
from test_safety_whole_flight import _straight

ROOT = Path(__file__).resolve().parents[1]
SIGMA_1000_M = 1.1117 / 1.2250  # ICAO standard atmosphere
SIGMA_2000_M = 1.0066 / 1.2250


def _frame(home_amsl_m: float) -> EnuFrame:
    return EnuFrame(Origin(41.0, 14.0, home_amsl_m))


def _item(frame: EnuFrame, command: int, e: float, n: float, z: float = 100.0, **kw: float):
    lat, lon, _ = frame.to_geodetic(e, n, z)
    return MissionItem(
        seq=0, frame=FRAME_GLOBAL_RELATIVE_ALT, command=command,
        x=deg_to_e7(float(lat)), y=deg_to_e7(float(lon)), z=z, **kw,
    )  # fmt: skip


def _end_loiter_occupancy(vid, frame, north, centre_e, radius, scaling, hold=None):
    items = [MissionItem(seq=0, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param2=20.0)]
    if hold is not None:
        items.append(_item(frame, CMD_NAV_LOITER_UNLIM, *hold, param3=radius))
    items += [
        _item(frame, CMD_NAV_WAYPOINT, 0.0, north),
        _item(frame, CMD_NAV_WAYPOINT, 2000.0, north),
        _item(frame, CMD_NAV_LOITER_UNLIM, centre_e, north, param3=radius),
    ]
    items = [it.with_seq(i) for i, it in enumerate(items)]
    return occupancy(
        vid, items, frame, _straight(0.0, north, 2000.0, north, 20.0),
        turn_radius_m=100.0, runin_speed_ms=20.0, loiter_scaling=scaling,
    )  # fmt: skip


def test_a_hold_at_a_high_site_is_occupied_and_left_at_the_radius_arduplane_circles():
    frame = _frame(900.0)  # the hold 100 m above home: 1000 m AMSL
    scaling = LoiterScaling.for_site("ardupilot", 900.0)
    occ = _end_loiter_occupancy("a", frame, 0.0, 2000.0, 320.0, scaling, hold=(-800.0, 0.0))
    band = loiter_band_m(320.0)
    for phase in ("hold", "end loiter"):
        (ring,) = [v for v in occ.volumes if v.phase == phase][0].parts[:1]
        assert ring.outer_m == pytest.approx(320.0 / SIGMA_1000_M + band, abs=0.3), phase
        assert ring.outer_m - (320.0 + band) > 32.0  # 352.6 m flown: the old ring missed 32.6 m
        # NAVL1_LIM_BANK may keep the commanded radius: the ring still reaches in to it
        assert ring.inner_m == pytest.approx(320.0 - band)
    # every release of the run-in starts on the circle as flown
    runin = next(p for p in occ.timed if p.phase == "run-in")
    for k in range(runin.east_m.shape[0]):
        first = int(np.argmax(runin.valid[k]))
        r = math.hypot(runin.east_m[k, first] + 800.0, runin.north_m[k, first])
        assert r == pytest.approx(320.0 / SIGMA_1000_M, abs=0.5), k
    # PX4's loiters are taken as commanded
    px4 = loiter_ring(0.0, 0.0, 320.0, band, 100.0, LoiterScaling.for_site("px4", 900.0))
    assert (px4.inner_m, px4.outer_m) == pytest.approx((320.0 - band, 320.0 + band))


def test_end_loiters_apart_as_commanded_lose_separation_where_arduplane_circles_them_wider():
    # two end loiters side by side at one altitude, their commanded rings 40 m apart (R_safe 20):
    # at a 1900 m site (2000 m AMSL) each is circled at 320 / sigma = 389.4 m, and they touch
    r = 320.0
    band = loiter_band_m(r)
    centre_gap_m = 2 * (r + band) + 40.0
    for home, sigma, lost in ((0.0, None, False), (1900.0, SIGMA_2000_M, True)):
        frame = _frame(home)
        scaling = LoiterScaling.for_site("ardupilot", home)
        a = _end_loiter_occupancy("a", frame, 0.0, 2000.0, r, scaling)
        b = _end_loiter_occupancy("b", frame, centre_gap_m, 2000.0, r, scaling)
        hit = next(h for h in pair_separation(a, b) if h.phases == "end loiter/end loiter")
        if sigma is None:  # 100 m AMSL: 320 x 1.0098 = 323.1 m, 3.1 m wider each
            assert hit.min_m == pytest.approx(40.0 - 2 * 3.1, abs=0.5)
        else:
            flown_outer = r / sigma + band
            assert hit.min_m == pytest.approx(max(centre_gap_m - 2 * flown_outer, 0.0), abs=0.5)
        assert bool(losses([hit], 20.0)) is lost


def _high_site_scenario(tmp_path: Path, home_amsl_m: float) -> Path:
    doc = yaml.safe_load((ROOT / "missions" / "paper_case3.yaml").read_text())
    doc["origin"]["alt"] = home_amsl_m
    doc["name"] = f"{doc['name']} at {home_amsl_m:g} m AMSL"
    path = tmp_path / "high.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_placement_at_a_high_site_keeps_the_loiters_apart_as_arduplane_circles_them(tmp_path):
    """Paper case 3 moved to a 2000 m site: every pair of holds and of end loiters that share an
    altitude band are R_safe apart with each circled at its radius / sigma (sigma from the
    altitudes' own standard atmosphere, interpolated in ICAO's table) plus its band."""
    from clotho_mission.pipeline import run_pipeline
    from clotho_mission.scenario.loader import load_scenario

    home = 2000.0
    run = run_pipeline(load_scenario(_high_site_scenario(tmp_path, home)))
    assert run.ok, run.plan.verification
    frame = run.plan.frame
    safety = run.plan.deconfliction.safety_distance_m

    def sigma(alt_amsl_m: float) -> float:  # ICAO: 1.0066 at 2000 m, 0.9091 at 3000 m (kg/m^3)
        return (1.0066 + (0.9091 - 1.0066) * (alt_amsl_m - 2000.0) / 1000.0) / 1.2250

    for kind in ("hold", "end"):
        rings = {}
        for vid, m in run.missions.items():
            loiters = [it for it in m.items if it.command == CMD_NAV_LOITER_UNLIM]
            it = loiters[0] if kind == "hold" else loiters[-1]
            e, n, _ = frame.to_enu(it.lat_deg, it.lon_deg, 0.0)
            r = abs(it.param3)
            rings[vid] = (float(e), float(n), r / sigma(home + it.z) + loiter_band_m(r), it.z)
        ids = sorted(rings)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                ea, na, oa, za = rings[a]
                eb, nb, ob, zb = rings[b]
                horizontal = math.hypot(ea - eb, na - nb) - oa - ob
                vertical = abs(za - zb) - 2 * ALTITUDE_BAND_M
                gap = math.hypot(max(horizontal, 0.0), max(vertical, 0.0))
                assert gap >= safety, (kind, a, b, gap)
    for report in run.whole_flight:
        assert not report.losses, [h.message(safety) for h in report.losses]
