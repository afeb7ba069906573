"""PNG of planned paths, the routes they use and the no-fly zones (like the paper's Figs 3 and 5).

Drawn from plain values (report.plot_data's :class:`PathDrawing` and :class:`ZoneDrawing`), so
that the ``plan`` command's plot process, forked before the planner is imported, needs only numpy
and matplotlib (cli.plan_plots).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")  # no display: render to memory, then write atomically

import numpy as np  # noqa: E402
from matplotlib import rcParams  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from clotho_mission.formats.atomic import write_bytes_atomic  # noqa: E402
from clotho_mission.report.plot_data import PathDrawing, ZoneDrawing, drawings  # noqa: E402
from clotho_mission.report.png import tight_png  # noqa: E402

if TYPE_CHECKING:
    from clotho_mission.geometry.path import Path


def _ring_codes(ring: NDArray[np.float64]) -> tuple[list[tuple[float, float]], list[int]]:
    pts = [tuple(p) for p in ring] + [tuple(ring[0])]
    codes = [MplPath.MOVETO] + [MplPath.LINETO] * (len(pts) - 2) + [MplPath.CLOSEPOLY]
    return pts, codes  # type: ignore[return-value]


def _zone_patch(zone: ZoneDrawing) -> PathPatch:
    verts: list[tuple[float, float]] = []
    codes: list[int] = []
    for ring in zone.rings:
        v, c = _ring_codes(ring)
        verts += v
        codes += c
    return PathPatch(
        MplPath(verts, codes), facecolor="#d62728", alpha=0.25, edgecolor="#a01010", lw=1.2
    )


def render_paths_png(
    vehicles: Sequence[tuple[str, Path, Sequence[Any]]],
    zones: Sequence[Any],
    title: str,
) -> bytes:
    """The figure as PNG bytes. ``vehicles`` are (id, Path, routes_used) (:func:`drawings`)."""
    return render_drawings_png(*drawings(vehicles, zones), title)


def render_drawings_png(
    paths: Sequence[PathDrawing], zones: Sequence[ZoneDrawing], title: str
) -> bytes:
    """The figure as PNG bytes. Routes are drawn as thin dashed lines across the plot, zones
    filled red, each path in its own colour with its start (circle) and goal (square)."""
    # a bare Figure (no pyplot figure manager to create and close): the same pixels
    fig = Figure(figsize=(8.0, 7.0), dpi=110)
    ax = fig.add_subplot()
    xs: list[float] = []
    ys: list[float] = []
    for zone in zones:
        ax.add_patch(_zone_patch(zone))
        xs += list(zone.rings[0][:, 0])
        ys += list(zone.rings[0][:, 1])
    colours = rcParams["axes.prop_cycle"].by_key()["color"]
    for p in paths:
        xs += list(p.track[:, 0])
        ys += list(p.track[:, 1])
    if not xs:
        xs, ys = [0.0, 1.0], [0.0, 1.0]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = 0.08 * max(x1 - x0, y1 - y0, 1.0)
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    span = 2.0 * math.hypot(x1 - x0, y1 - y0)
    for i, p in enumerate(paths):
        colour = colours[i % len(colours)]
        for j, (route_e, route_n, route_h) in enumerate(p.routes):
            c, d = math.cos(route_h), math.sin(route_h)
            ax.plot(
                [route_e - span * c, route_e + span * c],
                [route_n - span * d, route_n + span * d],
                ls="--",
                lw=0.6,
                color=colour,
                alpha=0.45,
                label=f"{p.vehicle_id} routes" if j == 0 else None,
            )
        ax.plot(
            p.track[:, 0],
            p.track[:, 1],
            lw=2.0,
            color=colour,
            label=f"{p.vehicle_id}: {p.length_m:.1f} m",
        )
        # turns (curved pieces) drawn over the path in a darker tone: one line, the pieces
        # apart (NaN between them), instead of an artist a piece
        if len(p.turns):
            ax.plot(
                p.turns[:, 0], p.turns[:, 1], lw=3.0, color=colour, alpha=0.6, solid_capstyle="butt"
            )
        e0, n0, h0 = p.start_pose
        e1, n1, h1 = p.end_pose
        ax.plot([e0], [n0], "o", color=colour, ms=7)
        ax.plot([e1], [n1], "s", color=colour, ms=7)
        arrow = 0.04 * max(x1 - x0, y1 - y0)
        for e, n, h in ((e0, n0, h0), (e1, n1, h1)):
            ax.annotate(
                "",
                xy=(e + arrow * math.cos(h), n + arrow * math.sin(h)),
                xytext=(e, n),
                arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5},
            )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.5)
    if paths:
        # beside the axes, never over a path (loc="best" searched every sample: ~0.6 s)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return tight_png(fig)


def plot_paths(
    path_png: str | os.PathLike[str],
    vehicles: Sequence[tuple[str, Path, Sequence[Any]]],
    zones: Sequence[Any],
    title: str,
) -> None:
    """Write the figure of :func:`render_paths_png` to ``path_png`` atomically."""
    write_bytes_atomic(path_png, render_paths_png(vehicles, zones, title))
