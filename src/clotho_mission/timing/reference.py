"""Reference motions s_r(t) = v_r t: the speeds every aircraft would fly without conflicts.

``simultaneous`` (the paper, section 5.3): a common arrival time T set by the longest flight at
cruise speed, T = max_i L_i / v_cruise_i; each aircraft's reference speed is L_i / T. A speed
outside [v_min, v_max] is moved into the interval, T itself is moved first when that lets every
aircraft still arrive together; when no common T exists at all (a short path that cannot fly
slowly enough beside a long one), speeds are clamped and a note says who cannot make it.
``cruise``: every aircraft flies its cruise speed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from clotho_mission.scenario.model import SpeedLimits


@dataclass(frozen=True)
class ReferencePlan:
    """Reference speed (m/s) and arrival time (s) per aircraft; ``common_arrival_s`` is None in
    cruise mode or when no common arrival was possible (``notes`` then says why)."""

    speeds_ms: Mapping[str, float]
    arrivals_s: Mapping[str, float]
    common_arrival_s: float | None
    notes: tuple[str, ...] = ()


def reference_plan(
    lengths_m: Mapping[str, float], speeds: Mapping[str, SpeedLimits], arrival: str
) -> ReferencePlan:
    """Reference speeds for ``arrival`` = "simultaneous" or "cruise" (see the module docstring)."""
    ids = list(lengths_m)
    if arrival == "cruise":
        v = {i: speeds[i].cruise_ms for i in ids}
        return ReferencePlan(v, {i: lengths_m[i] / v[i] for i in ids}, None)
    if arrival != "simultaneous":
        raise ValueError(f"arrival must be 'simultaneous' or 'cruise', got {arrival!r}")
    target = max(lengths_m[i] / speeds[i].cruise_ms for i in ids)
    earliest = max(lengths_m[i] / speeds[i].max_ms for i in ids)  # the slowest at full speed
    latest = min(lengths_m[i] / speeds[i].min_ms for i in ids)  # the quickest at stall margin
    notes: list[str] = []
    common: float | None
    if earliest <= latest:
        common = min(max(target, earliest), latest)
        if abs(common - target) > 1e-9:
            notes.append(
                f"common arrival moved from {target:.1f} s to {common:.1f} s so that every "
                "reference speed stays within its speed limits"
            )
        v = {i: lengths_m[i] / common for i in ids}
        # guard rounding at the interval ends
        v = {i: min(max(v[i], speeds[i].min_ms), speeds[i].max_ms) for i in ids}
    else:
        common = None
        v = {}
        for i in ids:
            raw = lengths_m[i] / target
            v[i] = min(max(raw, speeds[i].min_ms), speeds[i].max_ms)
            if raw < speeds[i].min_ms:
                notes.append(
                    f"{i}: no common arrival time is possible: its path ({lengths_m[i]:.0f} m) "
                    f"needs {raw:.1f} m/s to arrive at {target:.1f} s, below its minimum speed "
                    f"{speeds[i].min_ms:g} m/s; it flies {v[i]:g} m/s and arrives at "
                    f"{lengths_m[i] / v[i]:.1f} s"
                )
    return ReferencePlan(v, {i: lengths_m[i] / v[i] for i in ids}, common, tuple(notes))
