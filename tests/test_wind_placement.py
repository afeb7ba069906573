"""End loiters placed in a known wind, and the 10-aircraft case planned in 10 m/s of wind (issue 9).

* Placement repair: two aircraft flying east to goals 540 m apart, the higher-priority one arriving
  later. Placed in priority order, its end loiter tangent at its B is clear of the other's route
  (the other has passed by then) but leaves the other no end of its own: the other's loiter
  tangent at its B overlaps it, and every run-out flies through it. Placed the other way round,
  both fit. Checked against circle geometry and straight-line kinematics computed here.
* The bundled 10-aircraft case as flown in SITL (speed.min 10 m/s EAS, a takeoff) planned in
  10 m/s from 0, 90 and 270 deg: `plan` writes its missions and `clotho-mission verify` (which
  rebuilds every phase from the written items) finds every pair of phases >= R_safe, planned and
  as the items command.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.safety import placement, placement_pieces
from clotho_mission.safety.occupancy import Track, loiter_band_m
from clotho_mission.safety.placement import Aircraft, place_fleet

ROOT = Path(__file__).resolve().parents[1]
R_SAFE = 20.0
RADIUS = 320.0
WIND_MS, TOP_MS = 10.0, 25.0


def _eastbound(vid: str, north: float, speed: float) -> Aircraft:
    """Straight east from (0, north) to B = (2600, north) at ``speed``, no hold, end loiter."""
    t = np.arange(0.0, 2600.0 / speed, 0.1)
    t = np.append(t, 2600.0 / speed)
    track = Track(t, speed * t, np.full(len(t), north), np.full(len(t), 100.0))
    return Aircraft(
        vid, track, (0.0, north, 0.0), (2600.0, north, 0.0), 100.0, RADIUS, None, True,
        speed, speed, WIND_MS, TOP_MS,
    )  # fmt: skip


def _later_flight(a: Aircraft, end) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, east, north, up) from B on: straight to the run-out waypoint (climbing in proportion)
    at the speed at B, sampled every 0.1 s; just B when the loiter is tangent there."""
    e0, n0 = a.goal[0], a.goal[1]
    t_b = float(a.route.t_s[-1])
    if end.runout_en_m is None:
        return np.array([t_b]), np.array([e0]), np.array([n0]), np.array([a.altitude_m])
    e1, n1 = end.runout_en_m
    d = math.hypot(e1 - e0, n1 - n0)
    f = np.linspace(0.0, 1.0, int(d / (a.speed_at_b_ms * 0.1)) + 2)
    up = a.altitude_m + f * (end.altitude_m - a.altitude_m)
    return t_b + f * d / a.speed_at_b_ms, e0 + f * (e1 - e0), n0 + f * (n1 - n0), up


def _gap_to_loiter(t, e, n, up, other: Aircraft, end) -> float:
    """Closest 3-D approach of timed points to ``other``'s end-loiter ring (radius +- band, its
    altitude +- 5 m, occupied from its arrival at the loiter's entry on), by hand."""
    band = loiter_band_m(RADIUS, WIND_MS, TOP_MS)
    t_from = float(other.route.t_s[-1])
    if end.runout_en_m is not None:
        d = math.hypot(end.runout_en_m[0] - other.goal[0], end.runout_en_m[1] - other.goal[1])
        t_from += d / other.speed_at_b_ms
    live = t >= t_from
    if not live.any():
        return math.inf
    r = np.hypot(e[live] - end.centre_en_m[0], n[live] - end.centre_en_m[1])
    horizontal = np.maximum(np.abs(r - RADIUS) - band, 0.0)
    vertical = np.maximum(np.abs(up[live] - end.altitude_m) - 5.0, 0.0)
    return float(np.min(np.hypot(horizontal, vertical)))


def _loiter_gap(a_end, b_end) -> float:
    """Gap between two end-loiter rings (both occupied forever once entered), by hand."""
    band = loiter_band_m(RADIUS, WIND_MS, TOP_MS)
    d = math.hypot(a_end.centre_en_m[0] - b_end.centre_en_m[0],
                   a_end.centre_en_m[1] - b_end.centre_en_m[1])  # fmt: skip
    horizontal = max(d - 2.0 * (RADIUS + band), 0.0)
    vertical = max(abs(a_end.altitude_m - b_end.altitude_m) - 10.0, 0.0)
    return math.hypot(horizontal, vertical)


def _pair():
    """uav7 and uav10 of the 10-aircraft case in 10 m/s from 0 deg: B 540 m apart, 18 s apart."""
    first = _eastbound("first", 930.0, 2600.0 / 226.6)  # priority, B at 226.6 s
    second = _eastbound("second", 390.0, 2600.0 / 208.6)  # B at 208.6 s, 540 m south
    return first, second


@pytest.fixture
def one_altitude(monkeypatch):
    """One altitude for the end loiters, as where the fleet's other aircraft hold every other
    layer (the 10-aircraft case): the pair alone would otherwise climb out of the way."""
    monkeypatch.setattr(placement_pieces, "MAX_LAYERS", 0)


def test_an_end_loiter_that_blocks_a_later_aircraft_is_placed_after_it(one_altitude):
    first, second = _pair()
    placed, notes = place_fleet([first, second], R_SAFE)
    a, b = placed["first"].end, placed["second"].end
    assert a is not None and b is not None
    # by hand: the rings apart, each aircraft's way from B to its ring clear of the other's ring
    assert _loiter_gap(a, b) >= R_SAFE
    assert _gap_to_loiter(*_later_flight(second, b), first, a) >= R_SAFE
    assert _gap_to_loiter(*_later_flight(first, a), second, b) >= R_SAFE
    assert any("second: placed before first" in n for n in notes), notes
    assert not any("no end-loiter placement" in n for n in notes), notes


def test_placed_in_priority_order_alone_the_later_aircraft_has_no_end(one_altitude, monkeypatch):
    """The test above can fail: without the repair the second aircraft's best end breaks R_safe
    (what `plan` refused for the 10-aircraft case in 10 m/s from 0 and 270 deg)."""
    monkeypatch.setattr(placement, "MAX_REPAIRS", 0)
    first, second = _pair()
    placed, notes = place_fleet([first, second], R_SAFE)
    a, b = placed["first"].end, placed["second"].end
    assert a is not None and b is not None
    assert a.runout_en_m is None  # tangent at its B
    worst = min(
        _loiter_gap(a, b),
        _gap_to_loiter(*_later_flight(second, b), first, a),
        _gap_to_loiter(*_later_flight(first, a), second, b),
    )
    assert worst < R_SAFE
    assert any("second: no end-loiter placement" in n for n in notes), notes


# --- the 10-aircraft case in 10 m/s ----------------------------------------------------------

#: as flown in SITL: the bundled case (speed.min 10.5 m/s TAS, ArduPlane's AIRSPEED_MIN of 10 m/s
#: EAS at the site) with a takeoff
SITL_EDITS = (
    ("mission: {autopilot: ardupilot, start: hold, end: loiter}",
     "mission: {autopilot: ardupilot, start: hold, end: loiter, "
     "takeoff: {pitch_deg: 12, altitude: 50}}"),
)  # fmt: skip


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "clotho_mission", *args],
        capture_output=True, text=True, cwd=ROOT, timeout=900,
        env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip


@pytest.mark.parametrize("from_deg", [0, 90, 270])
def test_the_10_aircraft_case_in_10_ms_keeps_r_safe_in_every_phase(tmp_path, from_deg):
    """Refused before (issue 9): from 0 and 270 an end loiter placed where a later aircraft's
    run-out passes (13.7 / 7.2 m planned); from 90 the items flew 19.0 m apart, the speed changes
    issued at their boundaries, so ArduPlane's 2.7-s delay slowing down put uav7 6 s early where
    the plan slowed it to 1.5 m/s over the ground."""
    text = (ROOT / "missions" / "paper_case4_10uav.yaml").read_text()
    for old, new in SITL_EDITS:
        assert old in text
        text = text.replace(old, new)
    scenario = tmp_path / "case4_wind.yaml"
    scenario.write_text(text + f"\nwind: {{speed: 10, from_deg: {from_deg}}}\n")
    out = tmp_path / "out"
    done = _cli("plan", str(scenario), "-o", str(out), "--no-plots")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert (out / "uav1.waypoints").exists()
    checked = _cli("verify", str(out / "fleet_plan.json"), "--json")
    assert checked.returncode == 0, checked.stdout[-3000:]
    doc = json.loads(checked.stdout)
    plan = json.loads((out / "fleet_plan.json").read_text())
    assert plan["scenario"]["wind"] == [{"speed": 10.0, "from_deg": float(from_deg)}]
    models = {w["model"]: w for w in doc["whole_flight"]}
    assert set(models) == {"planned", "commanded"}
    for w in models.values():
        assert not w["losses"], w["losses"]
        phases = {p["phases"]: p["min_m"] for p in w["phases"]}
        for key in ("route/route", "end loiter/route", "end loiter/end loiter", "hold/hold",
                    "run-in/run-in", "hold/run-in"):  # fmt: skip
            assert key in phases, sorted(phases)
        for key, min_m in phases.items():
            if "takeoff" not in key:  # launches are the operator's: advice, not separation
                assert min_m >= R_SAFE - 1e-6, (w["model"], key, min_m)
