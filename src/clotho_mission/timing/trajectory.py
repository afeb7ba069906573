"""Timed trajectories along a path: the 1-D double integrator s'' = u (paper eq. 8).

A :class:`Trajectory` is a zero-order-hold (ZOH) profile: knots ``t_s`` with the state
(``s_m``, ``v_ms``) at each knot and the acceleration ``a_ms2[k]`` held constant on
[t_k, t_k+1). Between knots the motion is the exact solution of eq. (8),

    s(t_k + tau) = s_k + v_k tau + a_k tau^2 / 2,    v(t_k + tau) = v_k + a_k tau,

so resampling or evaluating at any time is exact, not an interpolation. ``a_ms2[-1]`` (at the
last knot, the arrival) is the acceleration held at arrival and has no interval of its own.
t = 0 is the moment the aircraft passes its start point A (s = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.geometry.path import Path, PathSamples

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """s(t), v(t), u(t) at knots ``t_s`` (ZOH acceleration, exact eq. 8 between knots)."""

    t_s: FloatArray
    s_m: FloatArray
    v_ms: FloatArray
    a_ms2: FloatArray

    def __post_init__(self) -> None:
        arrays = [
            np.asarray(a, dtype=float).ravel() for a in (self.t_s, self.s_m, self.v_ms, self.a_ms2)
        ]
        n = len(arrays[0])
        if n < 2 or any(len(a) != n for a in arrays):
            raise ValueError("a trajectory needs at least two knots and equal-length arrays")
        if np.any(np.diff(arrays[0]) <= 0):
            raise ValueError("trajectory knot times must increase strictly")
        for name, a in zip(("t_s", "s_m", "v_ms", "a_ms2"), arrays, strict=True):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    # -- basic facts --------------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Time from the start point A to the last knot (the arrival at the goal B)."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def arrival_s(self) -> float:
        return float(self.t_s[-1])

    def _locate(self, t: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        k = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 2)
        return k, t - self.t_s[k]

    def state_at(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(s, v, a) at times ``t_s`` (clipped to the trajectory's span), exact under ZOH."""
        t = np.clip(np.asarray(t_s, dtype=float), self.t_s[0], self.t_s[-1])
        k, tau = self._locate(t)
        a = self.a_ms2[k]
        s = self.s_m[k] + self.v_ms[k] * tau + 0.5 * a * tau * tau
        v = self.v_ms[k] + a * tau
        return s, v, a

    def s_at(self, t_s: ArrayLike) -> FloatArray:
        return self.state_at(t_s)[0]

    def v_at(self, t_s: ArrayLike) -> FloatArray:
        return self.state_at(t_s)[1]

    def time_at(self, s_m: ArrayLike) -> FloatArray:
        """The time the aircraft passes arc length ``s_m`` (speeds are positive, so s(t) is
        monotone; solved exactly inside the knot interval)."""
        s = np.clip(np.asarray(s_m, dtype=float), self.s_m[0], self.s_m[-1])
        k = np.clip(np.searchsorted(self.s_m, s, side="right") - 1, 0, len(self.t_s) - 2)
        ds = s - self.s_m[k]
        v0 = self.v_ms[k]
        a = self.a_ms2[k]
        disc = np.maximum(v0 * v0 + 2.0 * a * ds, 0.0)
        # tau = 2 ds / (v0 + sqrt(v0^2 + 2 a ds)): the stable root for any sign of a
        denom = v0 + np.sqrt(disc)
        tau = np.where(denom > 1e-12, 2.0 * ds / np.where(denom > 1e-12, denom, 1.0), 0.0)
        return np.asarray(self.t_s[k] + tau, dtype=float)

    def positions(self, path: Path, t_s: ArrayLike) -> PathSamples:
        """Where on ``path`` the aircraft is at times ``t_s`` (east/north/heading via path.sample)."""
        return path.sample(self.s_at(t_s))

    def times(self, max_step_s: float) -> FloatArray:
        """Times from start to arrival at most ``max_step_s`` apart, including every knot."""
        parts = []
        for a, b in zip(self.t_s[:-1], self.t_s[1:], strict=True):
            n = max(1, int(math.ceil((b - a) / max_step_s - 1e-9)))
            parts.append(np.linspace(a, b, n + 1)[:-1])
        parts.append(self.t_s[-1:])
        return np.concatenate(parts)

    def resampled(self, max_step_s: float) -> Trajectory:
        """The same motion with knots at most ``max_step_s`` apart (exact: ZOH knots are kept)."""
        t = self.times(max_step_s)
        s, v, a = self.state_at(t)
        # the acceleration held on [t_k, t_k+1) is the one of the original interval containing it
        k, _ = self._locate(t)
        a = self.a_ms2[k].copy()
        a[-1] = self.a_ms2[-1]
        return Trajectory(t, s, v, a)

    def to_dict(self) -> dict[str, list[float]]:
        return {
            "t_s": self.t_s.tolist(),
            "s_m": self.s_m.tolist(),
            "v_ms": self.v_ms.tolist(),
            "a_ms2": self.a_ms2.tolist(),
        }

    @staticmethod
    def from_dict(data: dict[str, object]) -> Trajectory:
        return Trajectory(
            np.asarray(data["t_s"], dtype=float),
            np.asarray(data["s_m"], dtype=float),
            np.asarray(data["v_ms"], dtype=float),
            np.asarray(data["a_ms2"], dtype=float),
        )


def integrate_zoh(
    dt_s: float, s0_m: float, v0_ms: float, u_ms2: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """States (s, v) at the N + 1 knots of eq. (8) discretised exactly with ZOH input ``u``.

    s_{k+1} = s_k + v_k dt + u_k dt^2 / 2,  v_{k+1} = v_k + u_k dt.
    """
    u = np.asarray(u_ms2, dtype=float)
    v = np.concatenate([[v0_ms], v0_ms + np.cumsum(u) * dt_s])
    ds = v[:-1] * dt_s + 0.5 * u * dt_s * dt_s
    s = np.concatenate([[s0_m], s0_m + np.cumsum(ds)])
    return s, v


def constant_speed(length_m: float, speed_ms: float) -> Trajectory:
    """Flying the whole path at one speed: the undisturbed reference s_r(t) = v_r t."""
    if not (length_m > 0 and speed_ms > 0):
        raise ValueError("constant_speed needs a positive length and speed")
    t_end = length_m / speed_ms
    return Trajectory(
        np.array([0.0, t_end]),
        np.array([0.0, length_m]),
        np.array([speed_ms, speed_ms]),
        np.array([0.0, 0.0]),
    )


def truncate_at_arrival(
    t_s: FloatArray, s_m: FloatArray, v_ms: FloatArray, u_ms2: FloatArray, length_m: float
) -> Trajectory:
    """Cut a ZOH profile (N + 1 knots, N inputs) where s first reaches ``length_m``.

    The optimiser's horizon runs past the goal on a virtual extension of the path; the plan ends
    at the exact arrival instant inside the interval where s crosses the path length.
    """
    reached = np.nonzero(s_m >= length_m - 1e-9)[0]
    if len(reached) == 0:
        raise ValueError("the profile never reaches the end of the path")
    j = int(reached[0])
    if j == 0:
        raise ValueError("the profile starts at the end of the path")
    k = j - 1
    ds = length_m - s_m[k]
    a = u_ms2[k]
    v0 = v_ms[k]
    tau = 2.0 * ds / (v0 + math.sqrt(max(v0 * v0 + 2.0 * a * ds, 0.0)))
    t = np.concatenate([t_s[: k + 1], [t_s[k] + tau]])
    s = np.concatenate([s_m[: k + 1], [length_m]])
    v = np.concatenate([v_ms[: k + 1], [v0 + a * tau]])
    acc = np.concatenate([u_ms2[: k + 1], [a]])
    if tau <= 1e-9 and k > 0:  # arrival on knot k itself: drop the zero-length interval
        t, s, v, acc = t[:-1], s[:-1], v[:-1], acc[:-1]
        s[-1] = length_m
    return Trajectory(t, s, v, acc)
