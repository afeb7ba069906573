"""Deconfliction plots as PNG bytes (matplotlib, Agg): mutual distances over time with the
R_safe line (paper Fig. 6b), planned speeds (Fig. 7a) and accelerations (Fig. 7b).

The ``*_png`` functions are pure (values in, bytes out); :func:`write_timing_plots` writes the
three files atomically. :func:`distance_curves_png` and :func:`profile_png` draw from plain arrays
(report.plot_data), so that the
``plan`` command's plot process, forked before the planner is imported, needs only numpy and
matplotlib (cli.plan_plots).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from clotho_mission.formats.atomic import write_bytes_atomic  # noqa: E402
from clotho_mission.report.plot_data import (  # noqa: E402
    acceleration_curves,
    mutual_distances,
    speed_curves,
)
from clotho_mission.report.png import tight_png  # noqa: E402

if TYPE_CHECKING:
    from clotho_mission.report.plot_data import Flight
    from clotho_mission.timing.trajectory import Trajectory

#: per vehicle id: times (s) and values
Curves = Mapping[str, tuple[np.ndarray, np.ndarray]]


def _png(fig: Figure) -> bytes:
    return tight_png(fig, dpi=120)


def distances_png(
    flights: Sequence[Flight], safety_distance_m: float, y_max_m: float | None = None
) -> bytes:
    """Fig. 6b: mutual distances over time, the safety distance as a dashed line
    (:func:`distance_curves_png` of :func:`mutual_distances`)."""
    t, pairs = mutual_distances(flights)
    return distance_curves_png(t, pairs, safety_distance_m, y_max_m)


def distance_curves_png(
    t: np.ndarray,
    pairs: Mapping[tuple[str, str], np.ndarray],
    safety_distance_m: float,
    y_max_m: float | None = None,
) -> bytes:
    """Fig. 6b from the times and each pair's distance. With many pairs only the ten closest
    are labelled; the rest are drawn thin and grey."""
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    closest = sorted(
        pairs, key=lambda k: np.nanmin(pairs[k]) if np.isfinite(pairs[k]).any() else np.inf
    )
    labelled = set(closest[:10])
    for key in reversed(closest):
        d = pairs[key]
        if key in labelled:
            ax.plot(t, d, lw=1.4, label=f"{key[0]}-{key[1]} (min {np.nanmin(d):.1f} m)")
        else:
            ax.plot(t, d, lw=0.6, color="0.75")
    ax.axhline(
        safety_distance_m, color="red", ls="--", lw=1.2, label=f"R_safe = {safety_distance_m:g} m"
    )
    finite = [np.nanmax(d) for d in pairs.values() if np.isfinite(d).any()]
    top = (
        y_max_m if y_max_m is not None else min(max(finite, default=100.0), 20 * safety_distance_m)
    )
    ax.set_ylim(0, max(top, 2 * safety_distance_m))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("mutual distance (m)")
    ax.set_title("Mutual distances during flight")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return _png(fig)


def profile_png(curves: Curves, which: str) -> bytes:
    """Speeds (``which`` = "speed") or accelerations (anything else: drawn as steps, held on
    each interval) of every vehicle over time."""
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot()
    for vid, (t, y) in curves.items():
        if which == "speed":
            ax.plot(t, y, lw=1.2, label=vid)
        else:  # ZOH acceleration: a step plot, held on each interval
            ax.step(t, y, where="post", lw=1.2, label=vid)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)" if which == "speed" else "acceleration (m/s²)")
    ax.set_title("Planned speeds" if which == "speed" else "Planned longitudinal accelerations")
    ax.grid(alpha=0.3)
    # beside the axes: loc="best" searches every sample of every curve
    ax.legend(
        fontsize=7,
        ncol=2 if len(curves) > 5 else 1,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
    )
    return _png(fig)


def speeds_png(trajectories: Mapping[str, Trajectory]) -> bytes:
    """Fig. 7a: planned speed of every aircraft over time."""
    return profile_png(speed_curves(trajectories), "speed")


def accelerations_png(trajectories: Mapping[str, Trajectory]) -> bytes:
    """Fig. 7b: planned (zero-order-hold) acceleration of every aircraft over time."""
    return profile_png(acceleration_curves(trajectories), "acceleration")


def write_timing_plots(
    out_dir: str | os.PathLike[str], flights: Sequence[Flight], safety_distance_m: float
) -> dict[str, FsPath]:
    """Write distances.png, speeds.png and accelerations.png atomically; return their paths."""
    out = FsPath(out_dir)
    trajectories = {f[0]: f[2] for f in flights}
    files = {
        "distances": (out / "distances.png", distances_png(flights, safety_distance_m)),
        "speeds": (out / "speeds.png", speeds_png(trajectories)),
        "accelerations": (out / "accelerations.png", accelerations_png(trajectories)),
    }
    for path, data in files.values():
        write_bytes_atomic(path, data)
    return {k: v[0] for k, v in files.items()}
