"""Figures of a robustness study (PNG, written atomically): the closest approach of every run,
the arrival errors per vehicle, where the closest approaches happen, and one replayed run."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from clotho_mission.formats.atomic import write_bytes_atomic  # noqa: E402
from clotho_mission.report.png import tight_png  # noqa: E402
from clotho_mission.robustness.fleet import FleetModel  # noqa: E402
from clotho_mission.robustness.flight import RunResults  # noqa: E402


def _save(fig: Figure, path: FsPath) -> None:
    write_bytes_atomic(path, tight_png(fig, dpi=110))


def _paths(ax: object, fm: FleetModel) -> None:
    for v, name in enumerate(fm.ids):
        lo, hi = int(fm.track_lo[v]), int(fm.track_hi[v]) + 2
        ax.plot(fm.track_e[lo:hi], fm.track_n[lo:hi], lw=0.8, color="0.6")  # type: ignore[attr-defined]
        ax.annotate(name, (fm.start_e_m[v], fm.start_n_m[v]), fontsize=7)  # type: ignore[attr-defined]


def plot_study(out: FsPath, fm: FleetModel, results: Mapping[str, RunResults]) -> None:
    """closest_approach.png, arrival_errors.png and closest_places.png in ``out``."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    finite = [r.min_m[np.isfinite(r.min_m)] for r in results.values()]
    top = max((float(np.max(x)) for x in finite if x.size), default=1.0)
    bins = np.linspace(0.0, top * 1.02, 60).tolist()
    for (mode, r), x in zip(results.items(), finite, strict=True):
        ax.hist(x, bins=bins, histtype="step", label=f"{mode} ({r.runs} runs)")
    ax.axvline(fm.safety_m, color="red", ls="--", label=f"R_safe {fm.safety_m:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("closest approach of any pair in the run (m)")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    _save(fig, out / "closest_approach.png")

    fig = Figure(figsize=(max(6, 0.7 * fm.vehicles * len(results)), 4))
    ax = fig.add_subplot()
    data, labels = [], []
    for mode, r in results.items():
        for v, name in enumerate(fm.ids):
            e = r.arrival_error_s[:, v]
            data.append(e[np.isfinite(e)])
            labels.append(f"{name}\n{mode}")
    ax.boxplot(data, whis=(1, 99), showfliers=False)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=6)
    ax.axhline(0.0, color="0.5", lw=0.5)
    ax.set_ylabel("arrival error at B (s), whiskers 1-99 %")
    _save(fig, out / "arrival_errors.png")

    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot()
    _paths(ax, fm)
    for mode, r in results.items():
        c = np.argmin(r.pair_min_m, axis=1)
        rows = np.arange(r.runs)
        d = r.pair_min_m[rows, c]
        worst = d < np.quantile(d, 0.05) if r.runs >= 20 else np.ones(r.runs, bool)
        ax.scatter(r.pair_e_m[rows, c][worst], r.pair_n_m[rows, c][worst], s=6,
                   label=f"{mode}: closest 5 % of runs")  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(fontsize=7)
    _save(fig, out / "closest_places.png")


def plot_replay(path: FsPath, fm: FleetModel, r: RunResults, mode: str) -> None:
    """One recorded run (``simulate(..., record=True)``): tracks and every pair's distance."""
    if r.track is None:
        raise ValueError("plot_replay needs a recorded run")
    tr = r.track
    fig = Figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1)
    _paths(ax, fm)
    for v, name in enumerate(fm.ids):
        ax.plot(tr.east_m[:, v], tr.north_m[:, v], lw=1.0, label=name)
    ax.set_aspect("equal")
    ax.set_title(f"seed {int(r.seeds[0])}, {mode}")
    ax.legend(fontsize=7)
    ax2 = fig.add_subplot(1, 2, 2)
    pi, pj = fm.pairs
    for a, b, name in zip(pi, pj, fm.pair_names(), strict=True):
        d = np.sqrt((tr.east_m[:, a] - tr.east_m[:, b]) ** 2 + (tr.north_m[:, a] - tr.north_m[:, b]) ** 2
                    + (tr.up_m[:, a] - tr.up_m[:, b]) ** 2)  # fmt: skip
        ax2.plot(tr.t_s, d, lw=0.8, label=name if fm.vehicles <= 5 else None)
    ax2.axhline(fm.safety_m, color="red", ls="--")
    ax2.set_yscale("log")
    ax2.set_xlabel("schedule time (s)")
    ax2.set_ylabel("distance (m)")
    if fm.vehicles <= 5:
        ax2.legend(fontsize=7)
    _save(fig, path)
