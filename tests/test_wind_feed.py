"""The time-keeping's wind feed (control.wind_feed): the wind triangle's part of the feed-forward
taken where a command will act, and the PI scaled by the triangle's airspeed-per-ground-speed.

The triangle is checked by hand; the closed loop in the simulated vehicle (its own L1 guidance,
TECS-like airspeed response and wind: sim.vehicle), against issue 9's goals. Before the wind feed
the 10-aircraft corridor in 10 m/s from 180 not in the scenario arrived 1.36 s apart in the
simulated fleet (ArduPlane SITL, the same plan and wind: 1.49 s, in the same order across the
fleet): the final turns through the crosswind changed each aircraft's wind component faster
than the low-passed deficit followed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.control import wind_feed
from clotho_mission.engine import SITL_TUNING
from clotho_mission.geometry.wind import airspeed_for_ms
from clotho_mission.pipeline import run_pipeline
from clotho_mission.robustness.fleet import IsaEasToTas
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import WindBand
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.fleet_flight import FlightSpec, KeepTime, fly
from clotho_mission.sim.wind import Wind

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 1.0  # issue 9: arrivals within 1 s (of the plan where the range allows, else together)
R_SAFE_M = 20.0
FROM_SOUTH = WindBand(10.0, 180.0).vector_ms  # blowing north at 10 m/s


def test_the_feed_is_the_wind_triangle_where_the_command_acts():
    east, north = 0.0, math.pi / 2
    now, ahead, gain = wind_feed.deficits_at_headings_ms(
        np.array([north, east]), np.array([east, north]), np.array([20.0, 18.0]),
        np.array([15.0, 15.0]), FROM_SOUTH,
    )  # fmt: skip
    # flying north at 20 m/s TAS in it: 30 m/s over the ground, deficit -10
    assert now[0] == pytest.approx(-10.0)
    # flying east at 18 m/s TAS, crabbing: sqrt(18^2 - 10^2) = 14.97 m/s over the ground
    assert now[1] == pytest.approx(18.0 - math.sqrt(18.0**2 - 100.0))
    # 15 m/s over the ground eastward needs sqrt(15^2 + 10^2) = 18.03 m/s of airspeed, and each
    # m/s more over the ground needs 15 / 18.03 m/s more airspeed
    assert ahead[0] == pytest.approx(math.hypot(15.0, 10.0) - 15.0)
    assert gain[0] == pytest.approx(15.0 / math.hypot(15.0, 10.0))
    # northward, a pure tailwind: 5 m/s of airspeed, one for one
    assert ahead[1] == pytest.approx(-10.0) and gain[1] == pytest.approx(1.0)


def _corridor(tmp_path: Path, wind: str | None):
    text = (ROOT / "missions" / "paper_case4_10uav.yaml").read_text(encoding="utf-8")
    if wind is not None:
        text += f"\nwind: {wind}\n"
    path = tmp_path / "corridor.yaml"
    path.write_text(text, encoding="utf-8")
    run = run_pipeline(load_scenario(path))
    assert run.ok
    return run.plan


def _fly(plan, speed_ms: float, from_deg: float, planned_wind: tuple[float, float]):
    specs = [
        FlightSpec.of(
            v, tas_at_a_ms=float(airspeed_for_ms(float(v.trajectory.v_ms[0]), v.path.start_pose[2], planned_wind))
        )
        for v in plan.vehicles
    ]  # fmt: skip
    speed = plan.vehicles[0].aircraft.speed
    af = Airframe(airspeed_min_ms=speed.min_ms, airspeed_max_ms=speed.max_ms, **SITL_TUNING)
    return fly(
        specs, plan.frame, af, Wind.constant(speed_ms, from_deg), KeepTime(shared_clock=True),
        eas_to_tas=IsaEasToTas(plan.origin.alt_m),
    )  # fmt: skip


def test_a_crosswind_the_plan_does_not_know_leaves_the_fleet_arriving_together(tmp_path):
    """10 m/s from 180, not in the scenario: the range cannot keep the plan (the shared clock
    slows the fleet), so the goal is the relative timing: arrivals within 1 s of each other,
    and R_safe kept from A to the last arrival (simulated: 0.31 s, closest 38.1 m)."""
    plan = _corridor(tmp_path, None)
    flown = _fly(plan, 10.0, 180.0, (0.0, 0.0))
    err = flown.arrival_error_s
    assert np.all(np.isfinite(err))
    assert float(np.max(err) - np.min(err)) <= GOAL_S, np.round(err, 2)
    assert np.min(flown.rate) < 0.9  # the clock did slow: the range could not keep the plan
    assert flown.closest_pair[2] >= R_SAFE_M, flown.closest_pair


def test_a_wind_the_plan_knows_is_kept_to_the_second_through_every_turn(tmp_path):
    """10 m/s from 0, planned in it: every aircraft at B within 1 s of the plan and every pair
    R_safe apart from A to the last arrival (simulated: -0.11..+0.06 s, closest 31.4 m; before
    the PI was scaled by the triangle, an aircraft planned at 6.3 m/s over the ground in the
    crosswind swung 2.9 s ahead at the central crossing: 20.2 m)."""
    plan = _corridor(tmp_path, "{speed: 10, from_deg: 0}")
    flown = _fly(plan, 10.0, 0.0, WindBand(10.0, 0.0).vector_ms)
    err = flown.arrival_error_s
    assert np.all(np.abs(err) <= GOAL_S), np.round(err, 2)
    assert flown.closest_pair[2] >= R_SAFE_M, flown.closest_pair
