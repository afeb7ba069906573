"""The release's pure core, driven by events: observations at given times and clock ticks.

No links, threads or clocks: each test feeds the core what an adapter would and checks the
commands it gives (release vehicle X at t, read X's position, refuse X with a reason).
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.fleet import release_core as core
from clotho_mission.fleet import release_timing as timing
from clotho_mission.fleet.release_core import (
    REFINE_LEAD_S,
    REFINE_LEADS_S,
    SCHEDULE_LEAD_S,
    Observation,
    PlannedRelease,
    Refusal,
    ReleaseGeometry,
)
from clotho_mission.fleet.release_timing import MAX_RETIME_S, Observe, Observed, Release, Tick
from clotho_mission.flight.release_model import Hold, PhaseTable, PursuitModel, time_to_pass
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario.model import Origin

FRAME = EnuFrame(Origin(41.1155, 14.1781, 50.0))
SPEED = 20.0
RADIUS = 120.0
NOW = 1_000.0
#: per vehicle: A (ENU m), the route's heading (ENU rad), the phase on its hold at NOW
FLEET = {"uav1": ((0.0, 0.0), 0.0, 0.3), "uav2": ((1000.0, -1000.0), math.pi / 2, 2.4)}
MODEL = PursuitModel()


def centre(vid: str) -> tuple[float, float]:
    (ae, an), heading, _ = FLEET[vid]
    return ae - 400 * math.cos(heading), an - 400 * math.sin(heading)


def geometry(vid: str) -> ReleaseGeometry:
    """A clockwise hold of RADIUS, centred 400 m before A, flown at SPEED (the mission on board)."""
    (ae, an), _, _ = FLEET[vid]
    hold_lat, hold_lon, _ = FRAME.to_geodetic(*centre(vid))
    a_lat, a_lon, _ = FRAME.to_geodetic(ae, an)
    return ReleaseGeometry(
        float(hold_lat), float(hold_lon), RADIUS, True, SPEED, float(a_lat), float(a_lon)
    )


def circling_state(vid: str, t: float) -> tuple[float, float, float, float]:
    """East, north, v_east, v_north of an aircraft circling its hold clockwise at SPEED."""
    ce, cn = centre(vid)
    phase = FLEET[vid][2] - SPEED / RADIUS * (t - NOW)
    course = phase - math.pi / 2
    return (
        ce + RADIUS * math.cos(phase),
        cn + RADIUS * math.sin(phase),
        SPEED * math.cos(course),
        SPEED * math.sin(course),
    )


def observe(vid: str, t: float, crossing: bool = False) -> Observation:
    e, n, ve, vn = circling_state(vid, t)
    if crossing:  # on the circle, but flying at its centre: joining the hold, not circling it
        ce, cn = centre(vid)
        e, n, ve, vn = ce, cn - RADIUS, 0.0, SPEED
    lat, lon, _ = FRAME.to_geodetic(e, n)
    return Observation(t, float(lat), float(lon), vn, ve)


def passage_s(vid: str, release_s: float) -> float:
    """When the aircraft, released at ``release_s`` where its circle puts it, passes A."""
    e, n, ve, vn = circling_state(vid, release_s)
    t = time_to_pass(
        e, n, math.atan2(vn, ve), SPEED, FLEET[vid][0], MODEL, -SPEED / RADIUS, centre(vid)
    )
    return release_s + float(t[0])


def schedule(vids: list[str], at_utc_s: float | None = None):
    geometries = {v: geometry(v) for v in vids}
    observations = {v: observe(v, NOW) for v in vids}
    prediction = core.predict(
        geometries, dict.fromkeys(vids, MODEL), observations, NOW, at_utc_s, 1.0
    )
    return geometries, core.choose(prediction, NOW, at_utc_s, 1.0)


def drive(state: timing.Timing, read) -> tuple[list[tuple[str, float]], Release]:
    """Run one vehicle's timing machine as an adapter would, on a clock that jumps to each wake:
    the commands seen (with the time) and the release."""
    seen = []
    while True:
        now = timing.next_wake_s(state)
        assert now is not None
        state, commands = timing.step(state, Tick(now))
        for command in commands:
            seen.append((type(command).__name__, now))
            if isinstance(command, Release):
                return seen, command
            state, more = timing.step(state, Observed(read(now)))
            assert more == []


def test_a_timed_fleet_is_released_at_its_computed_instants_and_passes_a_together():
    geometries, (plans, refusals) = schedule(["uav1", "uav2"])
    assert refusals == [] and list(plans) == ["uav1", "uav2"]
    t0 = plans["uav1"].row.predicted_a_utc_s
    for vid, plan in plans.items():
        assert plan.row.predicted_a_utc_s == t0
        # no release before the schedule's lead and the first refinement
        assert plan.row.release_at_utc_s >= NOW + SCHEDULE_LEAD_S + REFINE_LEAD_S
        state = timing.start_timing(vid, plan, geometries[vid], 1.0)
        seen, release = drive(state, lambda t, v=vid: observe(v, t))
        release_at = release.release_at_utc_s
        # read 10 s and 3 s before the release, then released at the (re-timed) instant
        assert [name for name, _ in seen] == ["Observe", "Observe", "Release"]
        assert seen[-1][1] == release_at
        assert release_at == pytest.approx(plan.row.release_at_utc_s, abs=0.05)
        # where the circle puts the aircraft at that instant, it passes A at T0
        assert passage_s(vid, release_at) == pytest.approx(t0, abs=0.1)


def test_a_release_at_means_the_instant_the_fleet_passes_a():
    at = NOW + 200.0
    geometries, (plans, refusals) = schedule(["uav1", "uav2"], at_utc_s=at)
    assert refusals == []
    for vid, plan in plans.items():
        assert plan.row.predicted_a_utc_s == at
        assert passage_s(vid, plan.row.release_at_utc_s) == pytest.approx(at, abs=0.1)


def test_an_at_the_fleet_cannot_make_refuses_every_vehicle_by_name():
    _, (plans, refusals) = schedule(["uav1", "uav2"], at_utc_s=NOW + 2.0)
    assert plans == {}
    assert [r.id for r in refusals] == ["uav1", "uav2"]
    assert all(r.reason.startswith("--at is too early") for r in refusals)


def test_the_tick_before_the_instant_releases_nothing_and_the_instant_releases():
    plan = _plan(release_at=500.0, t0=525.0, refine=False)  # nothing to refine from
    state = timing.start_timing("uav1", plan, geometry("uav1"), 1.0)
    state, commands = timing.step(state, Tick(499.999))
    assert commands == [] and timing.next_wake_s(state) == 500.0
    state, commands = timing.step(state, Tick(500.0))
    assert commands == [Release("uav1", 500.0, 525.0, 25.0, 1.0, 500.0, ())]
    assert timing.next_wake_s(state) is None
    with pytest.raises(ValueError, match="after the release"):
        timing.step(state, Tick(501.0))


def test_fresh_readings_are_asked_for_at_the_refine_leads_in_vehicle_seconds():
    plan = _plan(release_at=500.0, t0=525.0)
    state = timing.start_timing("uav1", plan, geometry("uav1"), 10.0)  # SITL at speed-up 10
    assert timing.next_wake_s(state) == pytest.approx(499.0)  # 10 vehicle s before
    state, commands = timing.step(state, Tick(499.0))
    assert commands == [Observe("uav1")]
    with pytest.raises(ValueError, match="awaited"):
        timing.step(state, Tick(499.1))
    state, _ = timing.step(state, Observed(None))  # none came: the release stays where it was
    assert state.release_at_utc_s == 500.0
    assert timing.next_wake_s(state) == pytest.approx(499.7)  # 3 vehicle s before
    with pytest.raises(ValueError, match="nobody asked for"):
        timing.step(state, Observed(None))


# Re-timing, against arithmetic: with the same time to A from every point of the circle, the only
# release that passes A at T0 is T0 minus that time, wherever the aircraft is seen.
TIME_TO_A_S = 25.0


def _plan(release_at: float, t0: float, refine: bool = True) -> core.Plan:
    """An injected schedule for uav1, with TIME_TO_A_S from every point (or no table to refine)."""
    angles = np.linspace(-math.pi, math.pi, 73)
    table = PhaseTable(angles, np.full_like(angles, TIME_TO_A_S)) if refine else None
    frame, hold, target = geometry("uav1").local()
    hold = Hold(hold.east_m, hold.north_m, hold.radius_m, hold.clockwise, SPEED)
    row = PlannedRelease("uav1", release_at, t0, t0 - release_at)
    return core.Plan(row, t0, hold, frame, target, table)


def _retimed(error_s: float, time_scale: float = 1.0) -> float:
    """The release after one fresh reading 10 vehicle s before a release planned ``error_s``
    (vehicle seconds) early for T0."""
    t0 = 1_100.0
    planned = t0 - (TIME_TO_A_S + error_s) / time_scale
    plan = _plan(planned, t0)
    state = timing.start_timing("uav1", plan, geometry("uav1"), time_scale)
    wake = timing.next_wake_s(state)
    assert wake is not None
    state, commands = timing.step(state, Tick(wake))
    assert commands == [Observe("uav1")]
    state, _ = timing.step(state, Observed(observe("uav1", wake)))
    return (state.release_at_utc_s - planned) * time_scale


def test_a_fresh_reading_retimes_the_release():
    assert _retimed(1.5) == pytest.approx(1.5, abs=0.06)
    assert _retimed(-2.0) == pytest.approx(-2.0, abs=0.06)
    assert _retimed(2.5, time_scale=10.0) == pytest.approx(2.5, abs=0.6)


def test_retiming_is_bounded_by_max_retime():
    # a correction beyond MAX_RETIME_S means the reading or the model is off: the plan stands
    assert _retimed(MAX_RETIME_S + 1.0) == 0.0
    assert _retimed(-(MAX_RETIME_S + 1.0)) == 0.0
    assert _retimed(MAX_RETIME_S + 0.5, time_scale=10.0) == 0.0


def test_the_release_reports_every_correction_asked_for_and_whether_it_was_made():
    """What the operator (and a flight's report) needs to tell a stale release from a late
    reading: the schedule's instant, then per re-reading the move it asked for and whether the
    move was made."""
    t0 = 1_100.0
    for error_s, applied in ((1.5, True), (MAX_RETIME_S + 1.0, False)):
        planned = t0 - (TIME_TO_A_S + error_s)
        state = timing.start_timing("uav1", _plan(planned, t0), geometry("uav1"), 1.0)
        _, release = drive(state, lambda t: observe("uav1", t))
        assert release.planned_release_at_utc_s == planned
        first, second = release.corrections
        assert (first.lead_s, second.lead_s) == (10.0, 3.0)
        assert first.moved_s == pytest.approx(error_s, abs=0.06) and first.applied is applied
        if applied:  # the second reading finds the release on time: (almost) nothing to move
            assert abs(second.moved_s) < 0.06 and second.applied
            assert release.release_at_utc_s == pytest.approx(planned + error_s, abs=0.06)
        else:  # refused again: released at the schedule's instant
            assert not second.applied and release.release_at_utc_s == planned


def _drifting_release(track: bool, drift: float = 1.03) -> tuple[float, float, Release]:
    """A release planned 400 s ahead on a hold the aircraft flies ``drift`` x faster round than
    the model, where the time to A from a point of the circle is 25 + 4 sin(angle) s (the plant
    and the plan's table alike): (the aircraft's passage of A, T0, the release)."""
    omega = SPEED / RADIUS
    phase0 = 1.3

    def angle(t: float, rate: float) -> float:
        return phase0 - rate * omega * (t - NOW)  # clockwise

    def passage(t: float) -> float:
        return t + TIME_TO_A_S + 4.0 * math.sin(angle(t, drift))

    planned = NOW + 400.0
    t0 = planned + TIME_TO_A_S + 4.0 * math.sin(angle(planned, 1.0))
    angles = np.linspace(-math.pi, math.pi, 721)
    table = PhaseTable(angles, TIME_TO_A_S + 4.0 * np.sin(angles))
    frame, hold, target = geometry("uav1").local()
    hold = Hold(hold.east_m, hold.north_m, hold.radius_m, hold.clockwise, SPEED)
    plan = core.Plan(PlannedRelease("uav1", planned, t0, t0 - planned), t0, hold, frame, target,
                     table)  # fmt: skip

    def read(t: float) -> Observation:
        a = angle(t, drift)
        ce, cn = centre("uav1")
        course = a - math.pi / 2
        e, n = ce + RADIUS * math.cos(a), cn + RADIUS * math.sin(a)
        lat, lon, _ = FRAME.to_geodetic(e, n)
        v = drift * SPEED
        return Observation(t, float(lat), float(lon), v * math.sin(course), v * math.cos(course))

    state = timing.start_timing("uav1", plan, geometry("uav1"), 1.0, now_s=NOW if track else None)
    seen, release = drive(state, read)
    if track:  # a reading every TRACK_PERIOD_S before the release of the moment, then the leads
        reads = np.array([t for kind, t in seen if kind == "Observe"])
        assert len(reads) == 14  # 370, 340, ..., 40 vehicle s before, then 10 and 3
        np.testing.assert_allclose(np.diff(reads[:-2]), timing.TRACK_PERIOD_S, atol=1.0)
        np.testing.assert_allclose(release.release_at_utc_s - reads[-2:], REFINE_LEADS_S, atol=0.5)
    return passage(release.release_at_utc_s), t0, release


def test_readings_every_track_period_follow_a_hold_that_drifts_from_its_model():
    """ArduPlane SITL flies its holds EAS2TAS (0.7-1 %) faster than its own TAS, a pitot 1.5 %
    off does the same, and 10 m/s of wind doubles it round the circle: 3 % over the 400 s to a
    release puts the aircraft 12 s ahead of the model. Read at the refine leads alone, the first
    correction is beyond MAX_RETIME_S, refused, and the aircraft misses A; read every
    TRACK_PERIOD_S, each correction is small and applied, and it passes A at T0."""
    alone, t0, refused = _drifting_release(track=False)
    assert not refused.corrections[0].applied and abs(alone - t0) > 2.0
    kept, t0, tracked = _drifting_release(track=True)
    assert all(c.applied for c in tracked.corrections), tracked.corrections
    assert max(abs(c.moved_s or 0.0) for c in tracked.corrections) < 1.0
    assert kept == pytest.approx(t0, abs=0.15)


def test_a_vehicle_not_circling_is_refused_by_name_and_none_released_without_partial():
    vids = ["uav1", "uav2"]
    geometries = {v: geometry(v) for v in vids}
    observations = {"uav1": observe("uav1", NOW), "uav2": observe("uav2", NOW, crossing=True)}
    still = core.not_circling(geometries, observations)
    assert still == ["uav2"]
    (refusal,) = core.untimeable(vids, observations, still)
    assert refusal.id == "uav2" and refusal.reason.startswith("is not circling its hold")
    prediction = core.predict(
        geometries, {"uav1": MODEL}, {"uav1": observations["uav1"]}, NOW, None, 1.0
    )
    plans, refusals = core.choose(prediction, NOW, None, 1.0)
    assert list(plans) == ["uav1"] and refusals == []
    going, held = core.all_or_none(vids, plans, allow_partial=False)
    assert going == []
    assert held == [
        Refusal("uav1", "not released: uav2 not ready (use --partial to release the rest)")
    ]
    assert core.all_or_none(vids, plans, allow_partial=True) == (["uav1"], [])


def test_a_vehicle_without_a_position_is_refused_and_says_how_to_start_anyway():
    (refusal,) = core.untimeable(["uav1", "uav2"], {"uav1": observe("uav1", NOW)}, [])
    assert refusal.id == "uav2"
    assert "reports no position (GLOBAL_POSITION_INT)" in refusal.reason
    assert "--simultaneous" in refusal.reason


def test_a_release_at_is_observed_shortly_before_not_now():
    at = NOW + 3600.0
    when = core.observe_at({v: geometry(v) for v in FLEET}, at, 1.0)
    assert at - 300.0 < when < at - SCHEDULE_LEAD_S


@pytest.mark.parametrize("module", [core, timing])
def test_the_core_has_no_threads_links_or_clocks(module):
    source = Path(module.__file__).read_text(encoding="utf-8")
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
    impure = {"threading", "concurrent", "socket", "time", "asyncio", "pymavlink", "select"}
    assert not {m for m in imported if m.split(".")[0] in impure}
    pure_core = ("clotho_mission.fleet.release_core",)  # the schedule, which the machine reads
    assert not {m for m in imported if m.startswith(("clotho_mission.mavlink", "clotho_mission.fleet")) and m not in pure_core}  # fmt: skip


def test_a_steep_stretch_of_the_arrival_curve_is_kept_and_a_flip_is_not():
    """Downwind on a hold in wind the passage of A moves 5-10 s per second of release for a
    whole stretch (measured on the 10-aircraft corridor's holds in 10 m/s: up to 5.5): those
    releases fly those arrivals, so they are roots. Where the turn flips side the phase table
    smears a jump of tens of seconds over a few steps (slopes 15-60): no root there, not even
    on its shallower edges. Until 2026-12-17 every step steeper than 4 was a jump, and ten
    vehicles' curves with their steep stretches cut out had no common T0."""
    from clotho_mission.flight.release_model import ArrivalCurve

    step = 0.1
    release = np.arange(0.0, 60.0, step)
    arrival = np.where(release < 20.0, 50.0 + 0.5 * release, 60.0 + 6.0 * (release - 20.0))
    # a flip at 40 s: 6 steps ramping 8, 20, 30, 30, 20, 8 (x step) back down, then level
    flip = np.array([8.0, 20.0, 30.0, 30.0, 20.0, 8.0]) * step
    k0 = int(round(40.0 / step))
    arrival[k0:] = arrival[k0] + 0.2 * (release[k0:] - 40.0)
    arrival[k0 + 1 : k0 + 7] = arrival[k0] - np.cumsum(flip)
    arrival[k0 + 7 :] = arrival[k0 + 6] + 0.2 * (release[k0 + 7 :] - release[k0 + 6])
    curve = ArrivalCurve(release, arrival, step)
    roots = curve.roots(121.3)  # on the steep stretch: 60 + 6 (r - 20) = 121.3 at r = 30.2167
    assert roots.size == 1 and roots[0] == pytest.approx(30.0 + 1.3 / 6.0, abs=1e-9)
    in_flip = 0.5 * (arrival[k0 + 2] + arrival[k0 + 3])
    edge = 0.5 * (arrival[k0] + arrival[k0 + 1])
    assert not [r for r in curve.roots(float(in_flip)) if 40.0 <= r <= 40.8]
    assert not [r for r in curve.roots(float(edge)) if 40.0 <= r <= 40.8]
    assert curve.jumps.sum() == 6
