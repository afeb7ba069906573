"""Mission generation: densification within the deviation tolerance and clear of zones, speed
changes where and as the autopilots execute them, the skeletons, and the item budget."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from clotho_mission.errors import MissionError
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import TurnLimits, turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn
from clotho_mission.mission import build_mission
from clotho_mission.mission.autopilot_speed import ARDUPLANE
from clotho_mission.mission.build import acceptance_radii
from clotho_mission.mission.densify import densify, grown_zone_union, leg_clearances
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_LAND_START,
    CMD_NAV_LAND,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
)
from clotho_mission.mission.speed_lead import lead_s
from clotho_mission.mission.speeds import schedule
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    LandSettings,
    MissionSettings,
    Origin,
    SpeedLimits,
    TakeoffSettings,
    Zone,
)
from clotho_mission.timing.trajectory import Trajectory, constant_speed

R = 260.0
FRAME = EnuFrame(Origin(41.1155, 14.1781, 50.0))


def _limits(radius: float = R) -> TurnLimits:
    return turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=radius)


AIRCRAFT = Aircraft(
    1 / R, _limits().sigma_max, R, 30.0, 10.0, SpeedLimits(12.0, 25.0, 18.0), AccelLimits(-1.0, 1.0)
)


def turn_path(turn_rad: float = math.pi / 2, straight_m: float = 1000.0, radius: float = R) -> Path:
    """Straight, a clothoid/arc/clothoid turn (Procedure 1) of ``turn_rad``, straight."""
    turn = make_turn(0.0, turn_rad, _limits(radius))
    segments = [
        Segment.line(-turn.offset_m - straight_m, 0.0, 0.0, straight_m),
        *turn.placed_at(0.0, 0.0),
    ]
    e, n, h, _ = segments[-1].end
    segments.append(Segment.line(e, n, h, straight_m))
    return Path.from_segments(segments)


def ramp(path: Path, v0: float, v1: float, t0: float, t1: float) -> Trajectory:
    """Speed v0 until t0, linear to v1 at t1, then v1 until the end of the path."""
    t = np.arange(0.0, 400.0, 0.1)
    v = np.interp(t, [0, t0, t1, 400], [v0, v0, v1, v1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.1)])
    end = int(np.searchsorted(s, path.length_m)) + 1
    return Trajectory(t[:end], s[:end], v[:end], np.gradient(v, t)[:end])


def _exact_deviation(path: Path, stations: np.ndarray) -> float:
    """Independent check: shapely distance of a 5 cm sampling of the curve to each leg."""
    dense = path.sample_spacing(0.05)
    legs = path.sample(stations)
    worst = 0.0
    for k in range(len(stations) - 1):
        mask = (dense.s_m >= stations[k]) & (dense.s_m <= stations[k + 1])
        leg = shapely.LineString(
            [(legs.east_m[k], legs.north_m[k]), (legs.east_m[k + 1], legs.north_m[k + 1])]
        )
        d = shapely.distance(shapely.points(dense.xy[mask]), leg)
        worst = max(worst, float(np.max(d)))
    return worst


def _route(mission) -> list:
    return [
        i
        for i in mission.items[mission.stats.start_seq : mission.stats.end_seq + 1]
        if i.command == CMD_NAV_WAYPOINT
    ]


def _enu(item) -> tuple[float, float]:
    e, n, _ = FRAME.point_to_enu(item.lat_deg, item.lon_deg, FRAME.origin.alt_m + item.z)
    return e, n


# -- densification ---------------------------------------------------------------------------
@pytest.mark.parametrize("tol", [1.0, 3.0, 5.0])
def test_every_leg_stays_within_the_tolerance_of_the_curve(tol: float):
    path = turn_path()
    d = densify(path, tol)
    assert d.max_deviation_m <= tol
    assert _exact_deviation(path, d.s_m) == pytest.approx(d.max_deviation_m, abs=2e-3)
    # and not wastefully: the legs use most of the tolerance
    assert d.max_deviation_m > 0.6 * tol


def test_ninety_degree_turn_r260_at_3m_needs_nine_waypoints():
    path = turn_path()
    d = densify(path, 3.0)
    # A, T_in, five points inside the turn, T_out, B: legs of about sqrt(8 tol R) = 79 m
    assert len(d.s_m) == 9
    inner = np.diff(d.s_m)[1:-1]
    assert np.all(inner < 90.0) and np.all(inner > 60.0)


def test_straights_carry_no_waypoints_inside_them():
    path = turn_path()
    d = densify(path, 3.0)
    first_line, last_line = path.segments[0], path.segments[-1]
    assert not np.any((d.s_m > 1e-6) & (d.s_m < first_line.length_m - 1e-6))
    assert not np.any(
        (d.s_m > path.length_m - last_line.length_m + 1e-6) & (d.s_m < path.length_m - 1e-6)
    )


def test_legs_are_split_where_chords_would_cut_into_a_zone():
    path = turn_path()
    # the zone fills the inside of the turn up to 1 m from the arc: the curve clears it, chords
    # with a sagitta above 1 m do not
    mid = path.sample([path.length_m / 2])
    heading = float(mid.heading_rad[0])
    centre = (
        float(mid.east_m[0]) - R * math.sin(heading),
        float(mid.north_m[0]) + R * math.cos(heading),
    )
    disk = shapely.Point(centre).buffer(R - 1.0, quad_segs=64)
    zone = Zone("inside", tuple(map(tuple, np.asarray(disk.exterior.coords)[:-1])))
    union = grown_zone_union([zone])
    curve = path.sample_spacing(1.0)
    assert float(np.min(shapely.distance(shapely.points(curve.xy), union))) > 0.5
    free = densify(path, 5.0)
    assert leg_clearances(free.east_m, free.north_m, union).min() < -1.0  # chords cut the zone
    kept = densify(path, 5.0, zones_union=union)
    assert kept.min_clearance_m >= 0.0
    assert kept.max_deviation_m <= 5.0
    assert len(kept.s_m) > len(free.s_m)


def test_acceptance_radius_rule():
    path = turn_path()
    d = densify(path, 3.0)
    r = acceptance_radii(d.east_m, d.north_m, 3.0)
    legs = np.hypot(np.diff(d.east_m), np.diff(d.north_m))
    heading = np.arctan2(np.diff(d.north_m), np.diff(d.east_m))
    delta = np.abs(np.diff(heading))
    assert np.all(r == np.floor(r)) and np.all(r >= 1) and np.all(r <= 255)
    assert np.all(r[1:-1] * delta <= 3.0 + 1e-9)  # the corner cut of an early switch
    assert np.all(r[:-1] <= 0.5 * legs + 1e-9) and np.all(r[1:] <= 0.5 * legs + 1e-9)
    assert np.all(r <= 15.0)


# -- speeds ----------------------------------------------------------------------------------
def _sigma(alt_amsl_m: float = 150.0) -> float:
    """ISA density ratio, closed form (1 - 2.25577e-5 h)^4.2559 (independent of the code)."""
    return (1.0 - 2.25577e-5 * alt_amsl_m) ** 4.2559


def _eas(tas_ms: float) -> float:
    return tas_ms * math.sqrt(_sigma())


def _tas(eas_ms: float) -> float:
    return eas_ms / math.sqrt(_sigma())


def test_constant_speed_gives_one_speed_command():
    path = turn_path()
    m = build_mission(
        "uav1",
        path,
        constant_speed(path.length_m, 18.0),
        100.0,
        MissionSettings(),
        FRAME,
        [],
        AIRCRAFT,
    )
    speeds = [i for i in m.items if i.command == CMD_DO_CHANGE_SPEED]
    # 18 m/s true at 150 m AMSL (home 50 m + 100 m) is ArduPlane's EAS 18 * sqrt(sigma)
    assert len(speeds) == 1 and speeds[0].param2 == pytest.approx(_eas(18.0), abs=0.006)
    assert (
        m.items.index(speeds[0]) < m.stats.hold_seq
    )  # set before the hold, not skipped by a release


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_speed_changes_follow_the_waypoint_where_the_new_speed_starts(autopilot: str):
    path = turn_path()
    traj = ramp(path, 18.0, 22.0, 40.0, 60.0)
    settings = MissionSettings(autopilot=autopilot)
    m = build_mission("uav1", path, traj, 100.0, settings, FRAME, [], AIRCRAFT)
    items = m.items
    changes = [k for k, i in enumerate(items) if i.command == CMD_DO_CHANGE_SPEED]
    assert len(changes) >= 1 + 4 // 1  # 4 m/s in steps of at most 2 x 0.5 m/s
    for k in changes:
        item = items[k]
        assert item.frame == FRAME_MISSION and item.param1 == 0.0 and item.param2 > 0
        assert item.param3 == (-1.0 if autopilot == "ardupilot" else 0.0)
        assert AIRCRAFT.speed.min_ms <= item.param2 <= AIRCRAFT.speed.max_ms
        assert round(item.param2, 2) == item.param2
    for k in changes[1:]:
        assert items[k - 1].command == CMD_NAV_WAYPOINT  # runs when that waypoint is reached
    # the commanded speed of each stretch stays within speed_step of the planned speed there; a
    # stretch starts where its change is issued (PX4) or that change's ArduPlane response lead
    # later in planned time (mission.speed_lead: issued early so the response is centred there)
    route = _route(m)
    s_of = {id(w): s for w, s in zip(route, m.route_s_m)}
    speeds = [_tas(items[changes[0]].param2)]
    starts = [0.0]
    for k in range(m.stats.start_seq, m.stats.end_seq + 1):
        if items[k].command == CMD_DO_CHANGE_SPEED:
            s_issue, new = s_of[id(items[k - 1])], _tas(items[k].param2)
            lead = lead_s(ARDUPLANE, speeds[-1], new) if autopilot == "ardupilot" else 0.0
            t_issue = float(np.interp(s_issue, traj.s_m, traj.t_s))
            starts.append(float(np.interp(t_issue + lead, traj.t_s, traj.s_m)))
            speeds.append(new)
    assert np.all(np.diff(starts) > 0)
    if autopilot == "ardupilot":  # issued early: before the planned speed starts to change
        assert starts[1] - s_of[id(items[changes[1] - 1])] > 10.0
    ends = [*starts[1:], path.length_m]
    for a, b, commanded in zip(starts, ends, speeds):
        mask = (traj.s_m >= a + 1.0) & (traj.s_m <= b - 1.0)
        assert np.all(np.abs(traj.v_ms[mask] - commanded) <= settings.speed_step_ms + 0.02)


def test_schedule_stretches_vary_by_at_most_the_speed_step():
    path = turn_path()
    traj = ramp(path, 18.0, 22.0, 40.0, 60.0)
    plan = schedule(traj, 0.5)
    t = np.linspace(0.0, traj.t_s[-1], 20001)
    s, v, _ = traj.state_at(t)
    for a, b, commanded in zip(plan.s_m[:-1], plan.s_m[1:], plan.speed_ms):
        inside = v[(s >= a) & (s <= b)]
        assert inside.max() - inside.min() <= 0.5 + 0.02
        assert np.all(np.abs(inside - commanded) <= 0.5 + 0.02)
    assert len(plan.speed_ms) == 8  # 4 m/s of ramp in 0.5 m/s stretches, plus the two ends
    assert plan.speed_ms[0] == pytest.approx(18.0, abs=0.3) and plan.speed_ms[-1] == pytest.approx(
        22.0, abs=0.3
    )


def test_speed_outside_the_airspeed_range_is_refused():
    path = turn_path()
    with pytest.raises(MissionError, match=r"uav7: .*outside the aircraft's airspeed range 12..25"):
        build_mission(
            "uav7",
            path,
            constant_speed(path.length_m, 27.0),
            100.0,
            MissionSettings(),
            FRAME,
            [],
            AIRCRAFT,
        )


# -- skeletons -------------------------------------------------------------------------------
def test_ardupilot_skeleton_with_takeoff_hold_and_loiter():
    path = turn_path()
    settings = MissionSettings(
        takeoff=TakeoffSettings(12.0, 60.0), hold_distance_m=400.0, loiter_radius_m=80.0
    )
    m = build_mission(
        "uav1", path, constant_speed(path.length_m, 18.0), 100.0, settings, FRAME, [], AIRCRAFT
    )
    items = m.items
    assert [i.seq for i in items] == list(range(len(items)))
    home = items[0]
    assert (home.command, home.frame, home.z) == (CMD_NAV_WAYPOINT, FRAME_GLOBAL, 50.0)
    assert (home.lat_deg, home.lon_deg) == (41.1155, 14.1781)
    assert items[1].command == CMD_NAV_TAKEOFF and (items[1].param1, items[1].z) == (12.0, 60.0)
    assert items[2].command == CMD_DO_CHANGE_SPEED
    hold = items[m.stats.hold_seq]
    assert hold.command == CMD_NAV_LOITER_UNLIM and hold.param3 == 80.0 and hold.z == 100.0
    a_e, a_n, a_h = path.start_pose
    assert _enu(hold) == pytest.approx(
        (a_e - 400.0 * math.cos(a_h), a_n - 400.0 * math.sin(a_h)), abs=0.02
    )
    start = items[m.stats.start_seq]
    assert start.command == CMD_NAV_WAYPOINT and _enu(start) == pytest.approx((a_e, a_n), abs=0.02)
    end = items[m.stats.end_seq]
    assert _enu(end) == pytest.approx(path.end_pose[:2], abs=0.02)
    last = items[-1]
    assert last.command == CMD_NAV_LOITER_UNLIM and (last.x, last.y) == (end.x, end.y)
    assert all(i.frame == FRAME_GLOBAL_RELATIVE_ALT for i in items[1:] if i.has_altitude)
    assert m.stats.item_count == len(items) and m.stats.max_leg_deviation_m <= 3.0


def test_px4_skeleton_has_no_home_item_and_starts_immediately():
    path = turn_path()
    settings = MissionSettings(autopilot="px4", start="immediate", end="rtl")
    m = build_mission(
        "uav2", path, constant_speed(path.length_m, 18.0), 100.0, settings, FRAME, [], AIRCRAFT
    )
    assert m.items[0].command == CMD_DO_CHANGE_SPEED and m.items[0].seq == 0
    assert m.stats.hold_seq is None and m.stats.start_seq == 1
    assert m.items[-1].command == CMD_NAV_RETURN_TO_LAUNCH and m.items[-1].frame == FRAME_MISSION
    assert not any(i.command == CMD_NAV_LOITER_UNLIM for i in m.items)
    assert all(i.frame == FRAME_MISSION for i in m.items if not i.has_altitude)
    assert m.home.lat_deg == 41.1155


def test_land_end_marks_the_landing_sequence():
    path = turn_path()
    land = LandSettings(east_m=-3000.0, north_m=2000.0, approach_heading_rad=math.pi)
    settings = MissionSettings(end="land", land=land)
    m = build_mission(
        "uav1", path, constant_speed(path.length_m, 18.0), 100.0, settings, FRAME, [], AIRCRAFT
    )
    tail = m.items[m.stats.end_seq + 1 :]
    assert [i.command for i in tail] == [CMD_DO_LAND_START, CMD_NAV_WAYPOINT, CMD_NAV_LAND]
    assert _enu(tail[2]) == pytest.approx((-3000.0, 2000.0), abs=0.02) and tail[2].z == 0.0
    # the approach point: 10 x altitude before touchdown on the approach heading (west)
    assert _enu(tail[1]) == pytest.approx((-3000.0 + 1000.0, 2000.0), abs=0.02)
    assert (tail[0].x, tail[0].y) == (tail[1].x, tail[1].y) and tail[0].frame == FRAME_MISSION


def test_bad_skeleton_settings_are_mission_errors():
    path = turn_path()
    traj = constant_speed(path.length_m, 18.0)
    with pytest.raises(MissionError, match="hold_distance"):
        build_mission(
            "uav1", path, traj, 100.0, MissionSettings(hold_distance_m=50.0), FRAME, [], AIRCRAFT
        )
    with pytest.raises(MissionError, match="mission.land"):
        build_mission("uav1", path, traj, 100.0, MissionSettings(end="land"), FRAME, [], AIRCRAFT)


# -- the item budget -------------------------------------------------------------------------
def _long_winding_path() -> Path:
    segments = [Segment.line(0.0, 0.0, 0.0, 300.0)]
    heading = 0.0
    for k in range(12):
        turn = make_turn(heading, heading + (1 if k % 2 == 0 else -1) * 2.5, _limits())
        e, n, _, _ = segments[-1].end
        placed = turn.placed_at(
            e + turn.offset_m * math.cos(heading), n + turn.offset_m * math.sin(heading)
        )
        segments.extend(placed)
        heading = placed[-1].end[2]
        e, n, _, _ = placed[-1].end
        segments.append(Segment.line(e, n, heading, 200.0))
    return Path.from_segments(segments)


def test_budget_grows_the_tolerance_to_fit():
    path = _long_winding_path()
    traj = constant_speed(path.length_m, 18.0)
    free = build_mission(
        "uav1", path, traj, 100.0, MissionSettings(max_items=1000), FRAME, [], AIRCRAFT
    )
    budget = free.stats.item_count - 20
    fitted = build_mission(
        "uav1", path, traj, 100.0, MissionSettings(max_items=budget), FRAME, [], AIRCRAFT
    )
    assert fitted.stats.item_count <= budget
    assert fitted.stats.deviation_tolerance_m > 3.0
    assert fitted.stats.max_leg_deviation_m <= fitted.stats.deviation_tolerance_m


def test_budget_that_cannot_fit_names_vehicle_count_and_options():
    path = _long_winding_path()
    traj = constant_speed(path.length_m, 18.0)
    with pytest.raises(MissionError) as err:
        build_mission("uav3", path, traj, 100.0, MissionSettings(max_items=20), FRAME, [], AIRCRAFT)
    text = str(err.value)
    assert text.startswith("uav3: the mission needs ")
    assert (
        "mission.max_items = 20" in text
        and "mission.max_deviation" in text
        and "mission.speed_step" in text
    )
    needed = int(text.split("needs ")[1].split(" ")[0])
    assert needed > 20


def test_zone_clearance_figures_are_reported():
    path = turn_path()
    zone = Zone("Z", ((-900.0, 100.0), (-700.0, 100.0), (-700.0, 300.0), (-900.0, 300.0)))
    m = build_mission(
        "uav1",
        path,
        constant_speed(path.length_m, 18.0),
        100.0,
        MissionSettings(),
        FRAME,
        [zone],
        AIRCRAFT,
    )
    assert m.stats.min_zone_clearance_m == pytest.approx(100.0, abs=1e-6)
    assert m.stats.planned_min_zone_clearance_m == pytest.approx(100.0, abs=0.01)
    grown = build_mission(
        "uav1",
        path,
        constant_speed(path.length_m, 18.0),
        100.0,
        MissionSettings(),
        FRAME,
        [zone],
        AIRCRAFT,
        zone_margin_m=30.0,
    )
    assert grown.stats.min_zone_clearance_m == pytest.approx(70.0, abs=1e-6)


def test_a_vanishing_last_segment_does_not_double_the_last_waypoint():
    base = turn_path()
    e, n, h = base.end_pose
    path = Path.from_segments([*base.segments, Segment.line(e, n, h, 1e-6)])
    d = densify(path, 3.0)
    assert np.all(np.diff(d.s_m) > 1e-2) and d.s_m[-1] == path.length_m


def test_hold_altitude_and_end_loiter_placement_are_written_as_given():
    from clotho_mission.mission.values import EndLoiter

    path = turn_path()
    traj = constant_speed(path.length_m, 18.0)
    settings = MissionSettings(hold_distance_m=400.0, loiter_radius_m=80.0)
    ge, gn, gh = path.end_pose
    runout = (ge + 300.0 * math.cos(gh), gn + 300.0 * math.sin(gh))
    centre = (runout[0] + 80.0 * math.sin(gh), runout[1] - 80.0 * math.cos(gh))
    m = build_mission(
        "uav", path, traj, 100.0, settings, FRAME, [], AIRCRAFT,
        hold_altitude_m=130.0, end_loiter=EndLoiter(centre, 80.0, 160.0, runout),
    )
    assert m.items[m.stats.hold_seq].z == 130.0
    assert m.items[m.stats.start_seq].z == 100.0
    last_wp, loiter = m.items[-2], m.items[-1]
    assert last_wp.command == CMD_NAV_WAYPOINT and last_wp.z == 160.0
    assert loiter.command == CMD_NAV_LOITER_UNLIM and loiter.param3 == 80.0 and loiter.z == 160.0
    alt0 = FRAME.origin.alt_m
    for item, (e, n) in ((last_wp, runout), (loiter, centre)):
        got_e, got_n, _ = FRAME.to_enu(item.lat_deg, item.lon_deg, alt0 + item.z)
        assert math.hypot(got_e - e, got_n - n) < 0.05
    # the goal B stays the route's last waypoint: the run-out comes after it
    b = m.items[m.stats.end_seq]
    got_e, got_n, _ = FRAME.to_enu(b.lat_deg, b.lon_deg, alt0 + b.z)
    assert math.hypot(got_e - ge, got_n - gn) < 0.05


def test_a_hold_or_end_loiter_inside_a_zone_is_refused():
    path = turn_path()
    traj = constant_speed(path.length_m, 18.0)
    a_e, a_n, _ = path.start_pose
    behind = Zone(
        "behind",
        ((a_e - 450.0, -50.0), (a_e - 350.0, -50.0), (a_e - 350.0, 50.0), (a_e - 450.0, 50.0)),
    )
    with pytest.raises(MissionError, match="hold loiter .* enters a no-fly zone"):
        build_mission(
            "uav1",
            path,
            traj,
            100.0,
            MissionSettings(hold_distance_m=400.0, loiter_radius_m=80.0),
            FRAME,
            [behind],
            AIRCRAFT,
        )
    b_e, b_n, _ = path.end_pose
    beside = Zone(
        "beside",
        (
            (b_e + 40.0, b_n - 50.0),
            (b_e + 140.0, b_n - 50.0),
            (b_e + 140.0, b_n + 50.0),
            (b_e + 40.0, b_n + 50.0),
        ),
    )
    with pytest.raises(MissionError, match="end loiter"):
        build_mission(
            "uav1",
            path,
            traj,
            100.0,
            MissionSettings(loiter_radius_m=80.0),
            FRAME,
            [beside],
            AIRCRAFT,
        )
    # RTL is flown by the autopilot: reported, not refused
    m = build_mission(
        "uav1",
        path,
        traj,
        100.0,
        MissionSettings(end="rtl", loiter_radius_m=80.0),
        FRAME,
        [beside],
        AIRCRAFT,
    )
    assert m.stats.end_clearance_m > 0


def test_a_trajectory_that_stops_short_of_the_goal_is_refused():
    path = turn_path()
    with pytest.raises(MissionError, match="trajectory ends at s = 2000.0 m"):
        build_mission(
            "uav1",
            path,
            constant_speed(2000.0, 18.0),
            100.0,
            MissionSettings(),
            FRAME,
            [],
            AIRCRAFT,
        )
