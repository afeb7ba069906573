"""The flight-space discretisation W = {C_1..C_m} (paper section 3, Definition 3).

How m maps to a grid (the paper only says "a grid of m points"): W has *exactly* m points, laid
out in ``rows = round(sqrt(m * height / width))`` rows (clipped to 1..m) so cells are as square as
the box allows; the m points are shared between rows as evenly as possible
(``diff(round(linspace(0, m, rows + 1)))``, so counts differ by at most one and the extra points sit
symmetrically), and each row's points are the centres of equal divisions of that row. Points are
cell centres, never on the box border. On the paper's square 2 km box this gives m = 16 -> 4 x 4
(250, 750, 1250, 1750 m), m = 8 -> rows of 3, 2, 3, m = 32 -> rows of 5, 6, 5, 5, 6, 5.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

Box = tuple[float, float, float, float]  # (min_east, min_north, max_east, max_north)


def workspace_box(
    points: Iterable[tuple[float, float]],
    zone_bounds: Iterable[Box],
    margin_m: float,
    min_extent_m: float,
) -> Box:
    """Bounding box of the start, goal and zone points grown by ``margin_m`` on every side; each
    side is then widened symmetrically to at least ``min_extent_m`` so a degenerate box (start and
    goal on one axis-parallel line, no zones) still gets a two-dimensional grid."""
    xs: list[float] = []
    ys: list[float] = []
    for e, n in points:
        xs.append(e)
        ys.append(n)
    for x0, y0, x1, y1 in zone_bounds:
        xs += [x0, x1]
        ys += [y0, y1]
    x0, x1 = min(xs) - margin_m, max(xs) + margin_m
    y0, y1 = min(ys) - margin_m, max(ys) + margin_m
    if x1 - x0 < min_extent_m:
        c = 0.5 * (x0 + x1)
        x0, x1 = c - 0.5 * min_extent_m, c + 0.5 * min_extent_m
    if y1 - y0 < min_extent_m:
        c = 0.5 * (y0 + y1)
        y0, y1 = c - 0.5 * min_extent_m, c + 0.5 * min_extent_m
    return (x0, y0, x1, y1)


def grid_points(box: Box, m: int) -> NDArray[np.float64]:
    """Exactly ``m`` points (m, 2) over ``box``, laid out as the module docstring says."""
    if m <= 0:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = box
    width, height = x1 - x0, y1 - y0
    rows = int(min(m, max(1, round(math.sqrt(m * height / width)))))
    counts = np.diff(np.round(np.linspace(0.0, m, rows + 1))).astype(int)
    out = []
    for r, count in enumerate(counts):
        y = y0 + (r + 0.5) * height / rows
        xs = x0 + (np.arange(count) + 0.5) * width / count
        out.append(np.stack([xs, np.full(count, y)], axis=-1))
    pts = np.concatenate(out)
    assert len(pts) == m
    return pts
