"""deconfliction.speed_headroom_ms: the schedule keeps part of each aircraft's speed range for
the time-keeper (issue 12: on the 10-aircraft corridor the deconfliction slowed seven aircraft to
the range's floor while they crossed, where the time-keeping could not correct them, and about
half the Monte-Carlo flights lost R_safe)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from tests.scenario_doc import scenario_doc, write_doc

from clotho_mission.errors import ScenarioError
from clotho_mission.geometry.path import Path as FlightPath
from clotho_mission.geometry.segments import Segment
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing import TimingVehicle, deconflict, separation
from clotho_mission.timing.deconflict import headroom_band

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
R_SAFE = 20.0
RANGE = SpeedLimits(min_ms=14.0, max_ms=22.0, cruise_ms=18.0)
ACCEL = AccelLimits(min_ms2=-0.35, max_ms2=0.9)


def _line(east: float, north: float, heading_deg: float) -> FlightPath:
    return FlightPath((Segment.line(east, north, math.radians(heading_deg), 2000.0),))


def _three_at_one_crossing() -> list[TimingVehicle]:
    """Three aircraft that reach the origin together at cruise: the two lower priorities must
    give way by seconds, which the slow acceleration limits make them do at the range's ends."""
    return [
        TimingVehicle(vid, _line(e, n, h), 100.0, RANGE, ACCEL)
        for vid, e, n, h in (
            ("lead", -1000.0, 0.0, 0.0),
            ("wing", 0.0, -1000.0, 90.0),
            ("third", -707.1, -707.1, 45.0),
        )
    ]


def _plan(headroom_ms: float):
    settings = DeconflictionSettings(
        safety_distance_m=R_SAFE,
        priority=("lead", "wing", "third"),
        speed_headroom_ms=headroom_ms,
    )
    return deconflict(_three_at_one_crossing(), settings)


def _speed_span(timing) -> tuple[float, float]:
    v = np.concatenate([x.trajectory.v_ms for x in timing.vehicles])
    return float(v.min()), float(v.max())


def _dense_min(timing) -> float:
    paths = {v.id: v.path for v in _three_at_one_crossing()}
    items = [(v.id, paths[v.id], v.trajectory, 100.0) for v in timing.vehicles]
    return min(p.min_m for p in separation(items, R_SAFE, max_step_s=0.01))


def test_without_headroom_the_schedule_runs_at_the_ends_of_the_range():
    # the situation the setting is for (if the solver stops using the whole range, the
    # headroom test below no longer shows anything: make the case harder)
    lo, hi = _speed_span(_plan(0.0))
    assert lo == pytest.approx(RANGE.min_ms, abs=1e-6) or hi == pytest.approx(
        RANGE.max_ms, abs=1e-6
    )


def test_a_headroom_keeps_every_planned_speed_that_far_inside_the_range_and_still_separates():
    h = 1.5
    timing = _plan(h)
    lo, hi = _speed_span(timing)
    # read off the trajectories themselves, not the solver's bounds
    assert lo >= RANGE.min_ms + h - 1e-6
    assert hi <= RANGE.max_ms - h + 1e-6
    assert _dense_min(timing) >= R_SAFE


def test_headroom_band():
    assert headroom_band(RANGE, 0.0) is RANGE
    assert headroom_band(RANGE, 2.0) == SpeedLimits(16.0, 20.0, 18.0)
    # the cruise speed is clipped into the band
    assert headroom_band(SpeedLimits(10.0, 30.0, 11.0), 3.0) == SpeedLimits(13.0, 27.0, 13.0)
    assert headroom_band(RANGE, 4.0) is None
    with pytest.raises(ValueError, match="leaves nothing"):
        _plan(4.0)


def test_the_setting_is_read_and_written(tmp_path: Path):
    s = load_scenario(MISSIONS / "paper_case4_10uav_headroom.yaml")
    assert s.deconfliction.speed_headroom_ms == 2.0
    # unset: chosen by the planner (timing.headroom)
    assert load_scenario(MISSIONS / "paper_case4_10uav.yaml").deconfliction.speed_headroom_ms is None
    doc = scenario_doc(deconfliction={"safety_distance": 20, "speed_headroom_ms": -1})
    with pytest.raises(ScenarioError) as caught:
        load_scenario(write_doc(tmp_path, doc))
    assert "deconfliction.speed_headroom_ms" in str(caught.value)
    assert "expected an airspeed in m/s >= 0, got -1" in str(caught.value)


def test_a_headroom_that_leaves_no_band_is_a_scenario_error(tmp_path: Path):
    doc = scenario_doc(deconfliction={"safety_distance": 20, "speed_headroom_ms": 10})
    with pytest.raises(ScenarioError) as caught:
        run_pipeline(load_scenario(write_doc(tmp_path, doc)))
    text = str(caught.value)
    assert "deconfliction.speed_headroom_ms" in text
    assert "5..25 m/s, got 10 m/s" in text


def test_unset_in_a_wind_the_planner_keeps_the_most_headroom_the_fleet_allows(tmp_path: Path):
    """Case 3 in 10 m/s from 0 with no setting: 1 m/s is kept (the schedule's ground speeds,
    read off the trajectories, stay 1 m/s inside each aircraft's wind band), it is written into
    the fleet plan and noted in the report; in still air the whole band is used, as the paper."""
    import yaml

    from clotho_mission.timing.ground_speed import ground_speed_limits

    doc = yaml.safe_load((MISSIONS / "paper_case3.yaml").read_text())
    doc["wind"] = {"speed": 10, "from_deg": 0}
    assert "speed_headroom_ms" not in doc["deconfliction"]
    scenario = load_scenario(write_doc(tmp_path, doc))
    assert scenario.deconfliction.speed_headroom_ms is None
    run = run_pipeline(scenario, workers=1)
    assert run.plan.deconfliction.speed_headroom_ms == 1.0
    assert any("speed headroom 1 m/s" in n for n in run.timing.notes)
    for v in run.plan.vehicles:
        wind = scenario.wind.vector_at(v.altitude_m)
        band = ground_speed_limits(v.id, v.path, v.aircraft.speed, [wind])
        assert float(np.min(v.trajectory.v_ms)) >= band.min_ms + 1.0 - 1e-6, v.id
        assert float(np.max(v.trajectory.v_ms)) <= band.max_ms - 1.0 + 1e-6, v.id
    still = run_pipeline(load_scenario(MISSIONS / "paper_case3.yaml"), workers=1)
    assert still.plan.deconfliction.speed_headroom_ms == 0.0


def test_a_headroom_the_fleet_cannot_be_deconflicted_with_is_given_up_for_the_next():
    from clotho_mission.errors import DeconflictionError
    from clotho_mission.timing.headroom import deconflict_with_headroom, headroom_candidates

    tried: list[float] = []

    def fake(settings: DeconflictionSettings):
        tried.append(settings.speed_headroom_ms)
        if settings.speed_headroom_ms > 0.4:
            raise DeconflictionError("no plan")
        return _plan(settings.speed_headroom_ms)

    unset = DeconflictionSettings(safety_distance_m=R_SAFE, priority=("lead", "wing", "third"))
    candidates = headroom_candidates(unset, windy=True, bands=[RANGE])
    assert candidates == (1.0, 0.5, 0.0)
    timing = deconflict_with_headroom(fake, unset, candidates)
    assert tried == [1.0, 0.5, 0.0] and timing.speed_headroom_ms == 0.0
    assert "1 m/s, 0.5 m/s left no plan" in timing.notes[-1]
    # the scenario's own value is the only one tried, and its failure is the error
    assert headroom_candidates(replace(unset, speed_headroom_ms=2.0), True, [RANGE]) == (2.0,)
    with pytest.raises(DeconflictionError, match="no plan"):
        deconflict_with_headroom(fake, unset, (2.0,))
    # still air: the whole band; a band too narrow for 1 m/s: only what fits
    assert headroom_candidates(unset, windy=False, bands=[RANGE]) == (0.0,)
    narrow = SpeedLimits(10.0, 11.5, 11.0)
    assert headroom_candidates(unset, windy=True, bands=[narrow]) == (0.5, 0.0)
