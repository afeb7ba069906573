"""The as-commanded check: what the items command, as timed ENU positions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn
from clotho_mission.mission import as_commanded_trajectory, build_mission
from clotho_mission.mission.as_flown import commanded_route
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    Home,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.safety.separation import closest_approaches
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    MissionSettings,
    Origin,
    SpeedLimits,
)
from clotho_mission.timing.trajectory import Trajectory, constant_speed

FRAME = EnuFrame(Origin(41.1155, 14.1781, 50.0))
ACCEL = AccelLimits(-2.0, 1.0)
R = 260.0


def _wp(e: float, n: float, alt: float = 100.0) -> MissionItem:
    lat, lon, _ = FRAME.point_to_geodetic(e, n, alt)
    return MissionItem(
        0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT, x=deg_to_e7(lat), y=deg_to_e7(lon), z=alt
    )


def _eas(tas_ms: float, alt_amsl_m: float = 150.0) -> float:
    """ArduPlane's DO_CHANGE_SPEED (EAS) for a true airspeed, from the ISA closed form
    sigma = (1 - 2.25577e-5 h)^4.2559 (the route flies at 100 m above a 50 m home)."""
    return tas_ms * math.sqrt((1.0 - 2.25577e-5 * alt_amsl_m) ** 4.2559)


def _speed(v: float) -> MissionItem:
    """DO_CHANGE_SPEED for a true airspeed ``v`` at the test routes' 150 m AMSL."""
    return MissionItem(0, FRAME_MISSION, CMD_DO_CHANGE_SPEED, param2=_eas(v), param3=-1.0)


def _numbered(items: list[MissionItem]) -> list[MissionItem]:
    return [i.with_seq(k) for k, i in enumerate(items)]


def _turn_flight(
    straight_m: float, speed: SpeedLimits, accel: AccelLimits
) -> tuple[Path, Aircraft]:
    """A straight of ``straight_m``, a 90 deg clothoid / arc / clothoid turn (R = 260 m at
    25 m/s, roll rate 10 deg/s) and another straight, with the aircraft that flies it."""
    limits = turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=R)
    turn = make_turn(0.0, math.pi / 2, limits)
    segments = [
        Segment.line(-turn.offset_m - straight_m, 0.0, 0.0, straight_m),
        *turn.placed_at(0.0, 0.0),
    ]
    e, n, h, _ = segments[-1].end
    segments.append(Segment.line(e, n, h, straight_m))
    aircraft = Aircraft(limits.kappa_max, limits.sigma_max, R, 30.0, 10.0, speed, accel)
    return Path.from_segments(segments), aircraft


def test_constant_speed_legs_take_length_over_speed():
    items = _numbered(
        [
            Home(41.1155, 14.1781, 50.0).as_item(),
            _speed(20.0),
            _wp(0, 0),
            _wp(1000, 0),
            _wp(1000, 600),
        ]
    )
    track = as_commanded_trajectory(items, FRAME, ACCEL, dt_s=0.1, response=None)
    assert track.t_s[0] == 0.0 and track.t_s[-1] == pytest.approx(1600.0 / 20.0, abs=2e-3)
    assert (track.east_m[0], track.north_m[0]) == pytest.approx((0.0, 0.0), abs=0.01)
    assert (track.east_m[-1], track.north_m[-1]) == pytest.approx((1000.0, 600.0), abs=0.01)
    assert track.up_m == pytest.approx(100.0, abs=0.1)
    at_50s = int(round(50.0 / 0.1))
    assert (track.east_m[at_50s], track.north_m[at_50s]) == pytest.approx((1000.0, 0.0), abs=0.01)
    assert np.all(np.diff(track.t_s) <= 0.1 + 1e-9)


def test_speed_change_runs_at_the_waypoint_before_it_and_respects_acceleration():
    # 20 m/s, at (1000, 0) command 24 m/s: 4 s at +1 m/s^2 over 88 m, then 24 m/s
    items = _numbered([_speed(20.0), _wp(0, 0), _wp(1000, 0), _speed(24.0), _wp(2000, 0)])
    track = as_commanded_trajectory(items, FRAME, ACCEL, dt_s=0.01, response=None)
    expected = 1000.0 / 20.0 + 4.0 + (1000.0 - 88.0) / 24.0
    assert track.t_s[-1] == pytest.approx(expected, abs=2e-3)
    k = int(round((50.0 + 2.0) / 0.01))  # half way through the acceleration
    assert track.east_m[k] == pytest.approx(1000.0 + 20.0 * 2.0 + 0.5 * 2.0 * 2.0, abs=0.01)


def test_deceleration_that_does_not_finish_on_a_short_leg_carries_on():
    items = _numbered(
        [_speed(24.0), _wp(0, 0), _wp(100, 0), _speed(12.0), _wp(130, 0), _wp(1130, 0)]
    )
    route = commanded_route(items, FRAME)
    assert route.initial_speed_ms == pytest.approx(24.0, abs=1e-3)
    assert route.speed_from_vertex_ms[1] == pytest.approx(12.0, abs=1e-3)
    track = as_commanded_trajectory(items, FRAME, ACCEL, dt_s=0.01, response=None)
    # 24 -> 12 at -2 m/s^2 needs 108 m: 30 m on the short leg, the rest on the next one
    t_dec = 6.0
    expected = 100.0 / 24.0 + t_dec + (1030.0 - 108.0) / 12.0
    assert track.t_s[-1] == pytest.approx(expected, abs=2e-3)


def test_route_starts_after_hold_and_stops_at_the_end_items():
    loiter = MissionItem(
        0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_LOITER_UNLIM, param3=80.0, x=1, y=1, z=100.0
    )
    items = _numbered(
        [
            Home(41.1155, 14.1781, 50.0).as_item(),
            _speed(18.0),
            loiter,
            _wp(0, 0),
            _wp(500, 0),
            loiter,
        ]
    )
    route = commanded_route(items, FRAME)
    assert len(route.east_m) == 2 and route.initial_speed_ms == pytest.approx(18.0, abs=1e-3)
    with pytest.raises(ValueError, match="no DO_CHANGE_SPEED"):
        commanded_route(_numbered([_wp(0, 0), _wp(10, 0)]), FRAME)


def test_built_mission_flies_close_to_the_planned_trajectory():
    path, aircraft = _turn_flight(1000.0, SpeedLimits(12.0, 25.0, 18.0), AccelLimits(-1.0, 1.0))
    t = np.arange(0.0, 200.0, 0.1)
    v = np.interp(t, [0, 30, 50, 200], [18, 18, 21, 21])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.1)])
    end = int(np.searchsorted(s, path.length_m)) + 1
    plan = Trajectory(t[:end], s[:end], v[:end], np.gradient(v, t)[:end])
    mission = build_mission("uav1", path, plan, 100.0, MissionSettings(), FRAME, [], aircraft)
    track = as_commanded_trajectory(mission.items, FRAME, aircraft.accel)
    planned = path.sample(plan.s_at(np.minimum(track.t_s, plan.t_s[-1])))
    gap = np.hypot(track.east_m - planned.east_m, track.north_m - planned.north_m)
    # densification (<= 3 m across the track) plus speed quantisation (0.5 m/s steps, equal
    # arrival times at every stretch boundary) keep the commanded flight within a few metres
    assert gap.max() < 12.0
    assert abs(track.t_s[-1] - plan.t_s[-1]) < 1.0
    baseline = as_commanded_trajectory(
        build_mission(
            "uav1",
            path,
            constant_speed(path.length_m, 18.0),
            100.0,
            MissionSettings(),
            FRAME,
            [],
            aircraft,
        ).items,
        FRAME,
        aircraft.accel,
    )
    assert baseline.t_s[-1] > track.t_s[-1] + 5.0  # the speed changes are really flown


def test_min_pairwise_distance_over_the_common_time():
    a = as_commanded_trajectory(_numbered([_speed(20.0), _wp(0, 0), _wp(2000, 0)]), FRAME)
    b = as_commanded_trajectory(_numbered([_speed(20.0), _wp(1000, -1000), _wp(1000, 1000)]), FRAME)
    (pair,) = closest_approaches({"a": a, "b": b})
    assert pair.min_m == pytest.approx(0.0, abs=0.5) and pair.t_s == pytest.approx(50.0, abs=0.1)


def test_fast_speed_change_inside_a_turn_is_not_averaged_away():
    # the plan brakes from 17 to 9.5 m/s in 1.5 s in the middle of the turn (as deconfliction
    # does); speed boundaries must not be moved onto a waypoint inside that change
    path, aircraft = _turn_flight(500.0, SpeedLimits(9.0, 25.0, 17.0), AccelLimits(-10.0, 10.0))
    t = np.arange(0.0, 300.0, 0.05)
    t_brake = (500.0 + 150.0) / 17.0
    v = np.interp(
        t,
        [0, t_brake, t_brake + 1.5, t_brake + 10, t_brake + 11.5, 300],
        [17, 17, 9.5, 9.5, 17, 17],
    )
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.05)])
    end = int(np.searchsorted(s, path.length_m)) + 1
    plan = Trajectory(t[:end], s[:end], v[:end], np.gradient(v, t)[:end])
    # PX4 issues each change at its boundary (mission.speed_lead: its response was not measured);
    # flown at the plan's own (instant-ish) acceleration this measures where the boundaries sit,
    # not the airframe (which needs about 10 s for that braking)
    px4 = MissionSettings(autopilot="px4")
    mission = build_mission("uav1", path, plan, 100.0, px4, FRAME, [], aircraft)
    track = as_commanded_trajectory(
        mission.items, FRAME, aircraft.accel, response=None, autopilot="px4"
    )
    planned = path.sample(plan.s_at(np.minimum(track.t_s, plan.t_s[-1])))
    gap = np.hypot(track.east_m - planned.east_m, track.north_m - planned.north_m)
    assert gap.max() < 4.5
    # ArduPlane's mission issues each change its response's lead early: flown with that response
    # it passes B within the goal of 1 s (issue 9); the same boundaries issued there do not
    ardu = build_mission("uav1", path, plan, 100.0, MissionSettings(), FRAME, [], aircraft)
    led = as_commanded_trajectory(ardu.items, FRAME)
    unled = as_commanded_trajectory(mission.items, FRAME, autopilot="px4")
    assert abs(led.t_s[-1] - plan.t_s[-1]) <= 1.0
    assert abs(unled.t_s[-1] - plan.t_s[-1]) > 1.0
