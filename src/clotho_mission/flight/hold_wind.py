"""A hold loiter flown in wind (pure): where on its circle an aircraft is after a time.

ArduPlane's loiter (L1) holds the *ground* circle; at a constant airspeed V_a in a wind W the
ground speed along the circle's tangent t is ``V_g = W.t + sqrt(V_a^2 - (W x t)^2)``: the wind's
along part plus what the airspeed has left after cancelling its cross part (faster downwind,
slower upwind; in still air V_a everywhere). The time to turn an angle is the integral of
``r / V_g`` over it; the aircraft's heading is that of the air velocity, ``V_g t - W``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def tangent_ground_speed(
    theta: FloatArray, sense: float, airspeed: float, we: float, wn: float
) -> FloatArray:
    """Ground speed along a circle's tangent (moving ``sense``: +1 counter-clockwise) at polar
    angle ``theta`` about its centre, for ``airspeed`` in the wind (we, wn)."""
    te, tn = -sense * np.sin(theta), sense * np.cos(theta)
    along = we * te + wn * tn
    cross = we * tn - wn * te
    return np.asarray(np.maximum(along + np.sqrt(np.maximum(airspeed**2 - cross**2, 0.0)), 0.5))


def period_s(radius_m: float, airspeed: float, wind: tuple[float, float]) -> float:
    """One turn of a ground circle of ``radius_m`` at ``airspeed`` in ``wind``."""
    theta = np.linspace(0.0, 2 * math.pi, 721)
    ground = tangent_ground_speed(theta, 1.0, airspeed, *wind)
    return float(np.trapezoid(radius_m / ground, theta))


def carried_round(
    centre_e: float,
    centre_n: float,
    re: float,
    rn: float,
    sense: float,
    airspeed: float,
    wind: tuple[float, float],
    after_s: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """From (re, rn) off the centre, ``after_s`` later: (east, north, heading, turn rate); the
    heading is the air's, the turn rate the course's (``sense V_g / r``)."""
    we, wn = wind
    r = max(math.hypot(re, rn), 1.0)
    theta0 = math.atan2(rn, re)
    after = np.asarray(after_s, dtype=float)
    slowest = max(airspeed - math.hypot(we, wn), 0.5)
    turns = int(float(np.max(np.abs(after), initial=0.0)) * slowest / (2 * math.pi * r)) + 2
    grid = np.linspace(0.0, 2 * math.pi * turns, 720 * turns + 1)
    ground = tangent_ground_speed(theta0 + sense * grid, sense, airspeed, we, wn)
    step = np.diff(grid) * r * 0.5 * (1.0 / ground[:-1] + 1.0 / ground[1:])
    times = np.concatenate([[0.0], np.cumsum(step)])
    theta = theta0 + sense * np.interp(after, times, grid)
    g = tangent_ground_speed(theta, sense, airspeed, we, wn)
    te, tn = -sense * np.sin(theta), sense * np.cos(theta)
    heading = np.arctan2(g * tn - wn, g * te - we)
    return centre_e + r * np.cos(theta), centre_n + r * np.sin(theta), heading, sense * g / r
