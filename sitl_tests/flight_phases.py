"""The closest approach of every pair of flown tracks, by the phases the two aircraft are in (pure).

Each vehicle's flight is cut into phases on the common clock (for the fleet flights: hold from
when it circles its hold to its release, run-in from the release to its passage of A, route from
A to B, end from B on). For every pair and every instant both tracks cover, the pair's phases
label the instant, e.g. ``"end/route"`` (names sorted); the minimum 3-D distance is kept per
label, with when and which pair.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def phase_at(t: np.ndarray, phases: Mapping[str, tuple[float, float]]) -> np.ndarray:
    """The phase name at each instant ("" outside every phase); later phases win at a boundary."""
    out = np.full(t.shape, "", dtype=object)
    for name, (start, end) in phases.items():
        out[(t >= start) & (t <= end)] = name
    return out


def phase_minima(
    ids: Sequence[str],
    tracks: Sequence[tuple[np.ndarray, np.ndarray]],
    phases: Sequence[Mapping[str, tuple[float, float]]],
    step_s: float = 0.1,
) -> dict[str, dict[str, Any]]:
    """Per pair-phase label: {"min_m", "t_s", "pair"} of the closest approach."""
    best: dict[str, dict[str, Any]] = {}
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            (ti, xi), (tj, xj) = tracks[i], tracks[j]
            start, end = max(ti[0], tj[0]), min(ti[-1], tj[-1])
            if end <= start:
                continue
            grid = np.arange(start, end, step_s)
            pi = np.column_stack([np.interp(grid, ti, xi[:, k]) for k in range(3)])
            pj = np.column_stack([np.interp(grid, tj, xj[:, k]) for k in range(3)])
            d = np.linalg.norm(pi - pj, axis=1)
            labels_i, labels_j = phase_at(grid, phases[i]), phase_at(grid, phases[j])
            for a, b in {(str(a), str(b)) for a, b in zip(labels_i, labels_j)}:
                if not a or not b:
                    continue
                mask = (labels_i == a) & (labels_j == b)
                k = int(np.argmin(np.where(mask, d, np.inf)))
                label = "/".join(sorted((a, b)))
                if label not in best or d[k] < best[label]["min_m"]:
                    best[label] = {
                        "min_m": float(d[k]),
                        "t_s": float(grid[k]),
                        "pair": [ids[i], ids[j]],
                    }
    return dict(sorted(best.items()))
