"""Where to issue each DO_CHANGE_SPEED so the airframe's response passes every stretch boundary
on time (pure).

A stretch's commanded speed is its time-mean planned speed (:mod:`clotho_mission.mission.speeds`):
an aircraft whose speed stepped to it at the stretch's start would pass every boundary at the
planned time. The airframe does not step. After a command it keeps its speed for the response's
delay ``d`` (ArduPlane: 0.5 s speeding up, 2.7 s slowing down,
:mod:`clotho_mission.mission.autopilot_speed`), then ramps to the new speed at TECS's rate limit
``dv/dt = r(v)``. Against the step, a change from ``v0`` to ``v1`` issued at ``t_c`` loses the distance

    D = (v1 - v0) * d + integral over the ramp of (v1 - v(t)) dt = (v1 - v0) * L,

    L = d + integral_{v0}^{v1} (v1 - v) / r(v) dv / (v1 - v0)      (the *lead*, seconds)

once the ramp is over: the response is the step delayed by ``L`` (the centroid of its rise;
``d + T/2`` for a constant-rate ramp of duration ``T``). Issuing the command ``L`` seconds before
the planned boundary time ``t_b`` therefore makes the flown distance equal the step's from the end
of the ramp on, so every later boundary is passed on time; at the boundary itself, mid-ramp, the
difference is at most ``(v1 - v0) T / 8`` (0.1 m for 1 m/s over 1 s). Without the lead each
slow-down came ``Delta v * 2.7 s`` of distance late and each speed-up ``Delta v * 0.5 s`` early: an
aircraft that speeds up and slows down again gains ``Delta v * 2.2 s`` of distance (uav3 of
paper case 3 passed B 1.1-1.2 s early in the sim in 6 and 10 m/s from 0 deg).

The issue point is the planned position at ``t_b - L`` (in a wind the ground position: the airspeed
lags in time, and the ground speed on a leg follows the airspeed). It must be a waypoint (the DO
item runs when the waypoint before it is reached), so the points are kept in order and at least a
minimum leg apart (the autopilot sequences one waypoint per update:
:mod:`clotho_mission.mission.sequencing`) and never after their boundary; where that moves a point
later than its ideal place the remaining lead is lost (a slow-down 2 s after a speed-up, whose
leads differ by more than the stretch). A point moves onto an existing waypoint when that shifts
its boundary's time by at most :data:`SNAP_TIME_S` (``|ds| |v1 - v0| / v^2``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from clotho_mission.mission.autopilot_speed import ARDUPLANE, SpeedResponseLike
from clotho_mission.mission.speeds import profile, time_at
from clotho_mission.mission.values import SpeedSchedule

FloatArray = NDArray[np.float64]

#: the ramp's integral is taken in pieces of this speed change (m/s)
LEAD_STEP_MS = 0.01
#: an issue point moves onto an existing waypoint when that shifts its boundary by at most this (s)
SNAP_TIME_S = 0.05
#: ... and by at most this distance (m), as mission.speeds.SNAP_M
SNAP_MAX_M = 30.0


def lead_s(response: SpeedResponseLike, v_from_ms: float, v_to_ms: float) -> float:
    """``L`` of the module docstring: the delay plus the ramp's centroid, for one step (TAS)."""
    step = v_to_ms - v_from_ms
    if abs(step) < 1e-9:
        return 0.0
    up = step > 0
    n = max(1, int(np.ceil(abs(step) / LEAD_STEP_MS)))
    edges = np.linspace(v_from_ms, v_to_ms, n + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    rate = np.array(
        [response.accel_max_ms2(v) if up else response.decel_max_ms2(v) for v in mid]
    )
    dt = np.abs(np.diff(edges)) / rate
    return response.delay_for_s(up) + float(np.sum((v_to_ms - mid) * dt) / step)


def issue_points(
    trajectory: object,
    bounds_s: FloatArray,
    speeds_ms: FloatArray,
    autopilot: str,
    stations_s: FloatArray,
    min_gap_m: float,
    response: SpeedResponseLike = ARDUPLANE,
) -> FloatArray:
    """Arc lengths at which to issue the changes to ``speeds_ms[1:]`` (true airspeeds of the
    stretches between ``bounds_s``, first 0, last the path end), each one ``lead_s`` before its
    boundary in planned time (module docstring), for ArduPlane; PX4's at the boundaries (its
    response was not measured). ``stations_s`` are existing waypoints to snap to, ``min_gap_m``
    the shortest leg between two issue points (and from A)."""
    inner = np.asarray(bounds_s, dtype=float)[1:-1]
    if autopilot != "ardupilot" or len(inner) == 0:
        return inner
    t, s, v = profile(trajectory)
    t_b = time_at(trajectory, inner)
    out = np.empty(len(inner))
    prev = -np.inf
    for k, b in enumerate(inner):
        v0, v1 = float(speeds_ms[k]), float(speeds_ms[k + 1])
        ideal = float(np.interp(t_b[k] - lead_s(response, v0, v1), t, s))
        near = stations_s[int(np.argmin(np.abs(stations_s - ideal)))]
        speed = max(float(np.interp(ideal, s, v)), 1.0)
        if abs(near - ideal) <= min(SNAP_MAX_M, SNAP_TIME_S * speed * speed / abs(v1 - v0)):
            ideal = float(near)
        if ideal < min_gap_m:  # no leg that short after A: issue it at A
            ideal = 0.0
        lo = 0.0 if k == 0 else prev + min_gap_m
        out[k] = prev = min(max(ideal, lo), float(b))
    return out


def speed_schedule(trajectory: object, bounds_s: FloatArray, issue_s: FloatArray) -> SpeedSchedule:
    """The stretches between ``bounds_s`` (first 0, last the path end) as issued at ``issue_s``
    (one per inner boundary, from :func:`issue_points`): when each command goes out in plan time,
    and the stretch's mean planned speed along the path (its length over its planned duration)."""
    bounds = np.asarray(bounds_s, dtype=float)
    t_b = time_at(trajectory, bounds)
    ground = np.diff(bounds) / np.maximum(np.diff(t_b), 1e-9)
    issue_t = np.concatenate([[0.0], time_at(trajectory, np.asarray(issue_s, dtype=float))])
    return SpeedSchedule(
        tuple(float(x) for x in np.maximum.accumulate(issue_t)), tuple(float(x) for x in ground)
    )
