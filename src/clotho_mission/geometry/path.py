"""A planned path: an ordered chain of primitives with exact lengths and vectorised sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.geometry.segments import Segment


@dataclass(frozen=True)
class PathSamples:
    """Samples of a path at arc lengths ``s_m``: positions, headings (ENU rad) and curvatures."""

    s_m: NDArray[np.float64]
    east_m: NDArray[np.float64]
    north_m: NDArray[np.float64]
    heading_rad: NDArray[np.float64]
    curvature_per_m: NDArray[np.float64]

    @property
    def xy(self) -> NDArray[np.float64]:
        return np.stack([self.east_m, self.north_m], axis=-1)


@dataclass(frozen=True)
class Path:
    """Primitives end to end from the start point A to the goal B. Zero-length pieces are dropped."""

    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("a path needs at least one segment")

    @staticmethod
    def from_segments(segments: list[Segment] | tuple[Segment, ...]) -> Path:
        kept = tuple(s for s in segments if s.length_m > 1e-9)
        return Path(kept if kept else tuple(segments[:1]))

    @cached_property
    def starts_m(self) -> NDArray[np.float64]:
        """Arc length at the start of each segment."""
        lengths = np.array([s.length_m for s in self.segments])
        return np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

    @cached_property
    def length_m(self) -> float:
        return float(math.fsum(s.length_m for s in self.segments))

    @property
    def start_pose(self) -> tuple[float, float, float]:
        first = self.segments[0]
        return (first.east0, first.north0, first.heading0)

    @property
    def end_pose(self) -> tuple[float, float, float]:
        e, n, h, _ = self.segments[-1].end
        return (e, n, h)

    def sample(self, s_m: ArrayLike) -> PathSamples:
        """Evaluate the path at arc lengths ``s_m`` (clipped to [0, length])."""
        s = np.clip(np.asarray(s_m, dtype=float).ravel(), 0.0, self.length_m)
        index = np.clip(
            np.searchsorted(self.starts_m, s, side="right") - 1, 0, len(self.segments) - 1
        )
        east = np.empty_like(s)
        north = np.empty_like(s)
        heading = np.empty_like(s)
        curvature = np.empty_like(s)
        for i in np.unique(index):
            mask = index == i
            seg = self.segments[i]
            local = s[mask] - self.starts_m[i]
            xy = seg.position_at(local)
            east[mask] = xy[:, 0]
            north[mask] = xy[:, 1]
            heading[mask] = seg.heading_at(local)
            curvature[mask] = seg.curvature_at(local)
        return PathSamples(s, east, north, heading, curvature)

    def sample_spacing(self, max_step_m: float) -> PathSamples:
        """Samples from start to goal at most ``max_step_m`` apart, always including both ends and
        every segment junction."""
        cuts = np.concatenate([self.starts_m, [self.length_m]])
        parts = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            n = max(1, int(math.ceil((b - a) / max_step_m)))
            parts.append(np.linspace(a, b, n + 1)[:-1])
        parts.append(np.array([self.length_m]))
        return self.sample(np.concatenate(parts))
