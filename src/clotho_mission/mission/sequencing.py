"""Waypoint sequencing as the autopilot does it, and the minimum waypoint spacing (pure).

The rules, from the source:

* ArduPlane ``Plane::verify_nav_wp`` (ArduPlane/commands_logic.cpp): a waypoint is complete when
  the aircraft is within its acceptance radius (NAV_WAYPOINT param2 when > 0; else
  ``nav_controller->turn_distance(WP_RADIUS, turn angle)``, L1's turn anticipation,
  min(WP_RADIUS, L1 distance) scaled by the turn angle / 90 deg), or when it has crossed the
  "finish line" through the waypoint perpendicular to the previous -> this leg
  (``past_interval_finish_line``).
* PX4 ``MissionBlock::is_mission_item_reached`` (src/modules/navigator/mission_block.cpp): for a
  fixed-wing the horizontal distance is within ``Navigator::get_acceptance_radius()`` (NAV_ACC_RAD,
  10 m by default, or the guidance's larger switch distance; the item's param2 is used for
  multicopters only) or the aircraft has passed the waypoint (``passed_curr_wp``: the dot
  product of previous -> current and current -> vehicle is positive).
* One NAV item per update: ``AP_Mission::update`` verifies only the current NAV command and
  starts the next one (and the DO items before it) in the same call; the next one is first
  verified in the following update, which ArduPlane runs at 10 Hz
  (:data:`~clotho_mission.mission.autopilot_speed.ARDUPLANE_NAV_PERIOD_S`).

So a waypoint k is loaded at the update that completes k - 1, which can come up to one period
after the aircraft entered k - 1's radius or crossed its line, and is first checked one period
later. If the aircraft is already inside k's radius (or past its line) by then, k is accepted
without the aircraft ever steering along the leg to it; a chain of such legs leaves the
autopilot behind its own mission (one waypoint per update while the aircraft flies past several)
and steering back to a target it has passed (in SITL, 25 waypoints 1.5-2 m apart at 20 m/s:
20 passed in 2 s, then an overshoot and a full loop). The aircraft enters k's radius
d_k - r_k - (d_{k-1} - r_{k-1}) after k - 1's, so a leg d_k is sequenced in time, whatever the
phase of the updates, when

    d_k > 2 v T + r_k - r_{k-1}        (T = navigation period, r = acceptance radius)

The minimum spacing this project states and generates adds one period of steering along the
leg and takes the worst case r_{k-1} = 0:

    d_min(v) = 3 v T + r_k

At T = 0.1 s: 6 m + r at 20 m/s, 7.5 m + r at 25 m/s. Our missions set r <= half the shorter
adjacent leg, so a leg of 6 v T is always enough (densification keeps legs at least that long
at the vehicle's top planned speed). :func:`sequence_waypoints` replays the rules above on the
commanded flight; a waypoint reached before its first check is a :class:`SequencingViolation`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.mission.autopilot_speed import AutopilotSpeedModel

FloatArray = NDArray[np.float64]

#: PX4's default NAV_ACC_RAD (m): its fixed-wing acceptance radius whatever the item's param2
PX4_ACCEPTANCE_RADIUS_M = 10.0


@dataclass(frozen=True)
class SequencingViolation:
    """A route waypoint (item ``seq``) reached ``early_s`` before the autopilot first checks
    it: its leg of ``leg_m`` flown at ``speed_ms`` is shorter than ``min_spacing_m``."""

    seq: int
    leg_m: float
    speed_ms: float
    min_spacing_m: float
    early_s: float

    def describe(self) -> str:
        return (
            f"waypoint seq {self.seq}: leg {self.leg_m:.1f} m at {self.speed_ms:.1f} m/s is shorter "
            f"than the {self.min_spacing_m:.1f} m the autopilot needs to sequence it (one waypoint "
            f"per update); it is reached {self.early_s:.3f} s before its first check and would be "
            "skipped, leaving the autopilot behind its mission"
        )


def acceptance_radii(radii_m: FloatArray, autopilot: str) -> FloatArray:
    """The acceptance radius each autopilot applies to NAV_WAYPOINTs with param2 = ``radii_m``."""
    r = np.asarray(radii_m, dtype=float)
    if autopilot == "px4":
        return np.full_like(r, PX4_ACCEPTANCE_RADIUS_M)
    return np.where(r > 0, r, 0.0)


def min_spacing_m(speed_ms: float, acceptance_radius_m: float, period_s: float) -> float:
    """d_min(v) = 3 v T + r (module docstring)."""
    return 3.0 * speed_ms * period_s + acceptance_radius_m


def densify_min_leg_m(speed_ms: float, period_s: float) -> float:
    """The leg length densification keeps at ``speed_ms``: 6 v T, which meets d_min(v) for any
    acceptance radius up to half the leg (our rule) and at least the 1 m floor above 3.3 m/s."""
    return 6.0 * speed_ms * period_s


def sequence_waypoints(
    distance_m: FloatArray,
    radii_m: FloatArray,
    seqs: Sequence[int],
    time_at: Callable[[FloatArray], FloatArray],
    response: AutopilotSpeedModel,
    autopilot: str = "ardupilot",
) -> list[SequencingViolation]:
    """Replay the sequencing of route vertices at along-route ``distance_m`` (vertex 0 = A,
    reached at t = 0) flown on the clock ``time_at(s)``; returns the waypoints reached before
    their first check."""
    period = response.nav_period_s
    d = np.asarray(distance_m, dtype=float)
    n = len(d)
    if n < 2:
        return []
    r = acceptance_radii(np.asarray(radii_m, dtype=float), autopilot)
    reach_s = np.maximum(d - r, np.concatenate([[0.0], d[:-1]]))
    reach_t = np.asarray(time_at(reach_s), dtype=float)
    vertex_t = np.asarray(time_at(d), dtype=float)
    out = []
    done = 0.0  # the update that completed the previous waypoint (A at t = 0)
    for k in range(1, n):
        first_check = done + period
        if reach_t[k] < first_check - 1e-9:
            leg = float(d[k] - d[k - 1])
            dt = float(vertex_t[k] - vertex_t[k - 1])
            speed = leg / dt if dt > 0 else math.nan
            out.append(
                SequencingViolation(
                    int(seqs[k]) if k < len(seqs) else k,
                    leg,
                    speed,
                    min_spacing_m(speed, float(r[k]), period),
                    float(first_check - reach_t[k]),
                )
            )
        done = period * math.ceil(max(reach_t[k], first_check) / period - 1e-9)
    return out
