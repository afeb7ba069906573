"""L1 lateral guidance, vectorised over runs: waypoint legs and loiters.

Written after ArduPlane's AP_L1_Control (Park, Deyst & How's L1 law), in its own north-east
frame so that the signs read as there: vectors are (north, east), ``a % b = a_n b_e - a_e b_n``,
a positive lateral acceleration turns right (clockwise seen from above).

- L1 distance ``L1 = damping * period * V_g / pi``, gain ``K_L1 = 4 damping^2``, demand
  ``K_L1 V_g^2 / L1 sin(Nu)`` with ``Nu`` clamped to +-90 deg.
- Leg A->B: ``Nu = Nu1 + Nu2``; ``Nu2`` the angle of the ground velocity to the track,
  ``sin(Nu1)`` the cross-track error over L1 clamped to +-0.7071 (45 deg capture). Behind A by
  more than 135 deg and farther than L1: fly to A. More than 3 s of ground speed past B: fly
  back to B (what makes ArduPlane loop when its mission falls behind the aircraft).
- Loiter: capture (L1 towards the centre) while outside the circle and its demand is the larger
  one, else a PD law on the radial error (``omega = 2 pi / period``, ``Kx = omega^2``,
  ``Kv = 2 damping omega``) plus the centripetal term ``V_t^2 / max(r/2, r + err)``.
- Indecision: when the target is behind (|Nu| > 0.9 pi now and before, heading more than
  120 deg off the bearing to the target) and Nu changes sign, the previous Nu is kept.

Left out: the cross-track integrator (NAVL1_XTRACK_I, which trims out sensor bias the simulation
does not have) and the loiter radius's EAS-to-TAS scaling at altitude.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

INDECISION_NU = 0.9 * math.pi
_L1_OVER = 0.3183099  # 1/pi, as ArduPlane writes it


def _cross(an: FloatArray, ae: FloatArray, bn: FloatArray, be: FloatArray) -> FloatArray:
    return an * be - ae * bn


def _unit(n: FloatArray, e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    length = np.hypot(n, e)
    safe = np.where(length > 1e-9, length, 1.0)
    return n / safe, e / safe, length


def _indecision(nu: FloatArray, last_nu: FloatArray, bearing_off: FloatArray) -> FloatArray:
    keep = (
        (np.abs(nu) > INDECISION_NU)
        & (np.abs(last_nu) > INDECISION_NU)
        & (np.abs(bearing_off) > math.radians(120.0))
        & (nu * last_nu < 0.0)
    )
    return np.where(keep, last_nu, nu)


def _bearing_off(
    pn: FloatArray, pe: FloatArray, tn: FloatArray, te: FloatArray, yaw: FloatArray
) -> FloatArray:
    """Target bearing minus the aircraft's yaw, wrapped to (-pi, pi]."""
    bearing = np.arctan2(te - pe, tn - pn)
    return (bearing - yaw + math.pi) % (2.0 * math.pi) - math.pi


def _l1_accel(nu: FloatArray, gs: FloatArray, period_s: float, damping: float) -> FloatArray:
    l1 = _L1_OVER * damping * period_s * gs
    k_l1 = 4.0 * damping * damping
    return (
        k_l1
        * gs
        * gs
        / np.maximum(l1, 1e-6)
        * np.sin(np.minimum(np.maximum(nu, -math.pi / 2), math.pi / 2))
    )


def waypoint_accel(
    pn: FloatArray,
    pe: FloatArray,
    vn: FloatArray,
    ve: FloatArray,
    yaw: FloatArray,
    an: FloatArray,
    ae: FloatArray,
    bn: FloatArray,
    be: FloatArray,
    last_nu: FloatArray,
    period_s: float,
    damping: float,
) -> tuple[FloatArray, FloatArray]:
    """(lateral acceleration demand m/s^2, Nu) for the leg from A=(an, ae) to B=(bn, be)."""
    gs = np.hypot(vn, ve)
    slow = gs < 0.1
    vn = np.where(slow, 0.1 * np.cos(yaw), vn)
    ve = np.where(slow, 0.1 * np.sin(yaw), ve)
    gs = np.maximum(gs, 0.1)
    l1 = _L1_OVER * damping * period_s * gs

    abn, abe = bn - an, be - ae
    ab_len = np.hypot(abn, abe)
    short = ab_len < 1e-6
    abn = np.where(short, bn - pn, abn)
    abe = np.where(short, be - pe, abe)
    very = np.hypot(abn, abe) < 1e-6
    abn = np.where(very, np.cos(yaw), abn)
    abe = np.where(very, np.sin(yaw), abe)
    un, ue, _ = _unit(abn, abe)

    a_n, a_e = pn - an, pe - ae
    xtrack = _cross(a_n, a_e, un, ue)
    a_dist = np.hypot(a_n, a_e)
    along = a_n * un + a_e * ue

    to_a = (a_dist > l1) & (along / np.maximum(a_dist, 1.0) < -0.7071)
    past_b = ~to_a & (along > ab_len + gs * 3.0)

    # fly to a point: Nu between the ground velocity and the line of sight
    ta_n, ta_e, _ = _unit(-a_n, -a_e)
    nu_a = np.arctan2(_cross(vn, ve, ta_n, ta_e), vn * ta_n + ve * ta_e)
    tb_n, tb_e, _ = _unit(bn - pn, be - pe)
    nu_b = np.arctan2(_cross(vn, ve, tb_n, tb_e), vn * tb_n + ve * tb_e)
    # track the line
    nu2 = np.arctan2(_cross(vn, ve, un, ue), vn * un + ve * ue)
    nu1 = np.arcsin(np.minimum(np.maximum(xtrack / np.maximum(l1, 0.1), -0.7071), 0.7071))
    nu = np.where(to_a, nu_a, np.where(past_b, nu_b, nu1 + nu2))

    nu = _indecision(nu, last_nu, _bearing_off(pn, pe, bn, be, yaw))
    return _l1_accel(nu, gs, period_s, damping), nu


def loiter_accel(
    pn: FloatArray,
    pe: FloatArray,
    vn: FloatArray,
    ve: FloatArray,
    yaw: FloatArray,
    cn: FloatArray,
    ce: FloatArray,
    radius_m: FloatArray,
    direction: FloatArray,
    last_nu: FloatArray,
    period_s: float,
    damping: float,
) -> tuple[FloatArray, FloatArray]:
    """(lateral acceleration demand, Nu) to circle (cn, ce) at ``radius_m``; ``direction`` +1
    clockwise, -1 counter-clockwise."""
    omega = 2.0 * math.pi / period_s
    kx = omega * omega
    kv = 2.0 * damping * omega
    gs = np.maximum(np.hypot(vn, ve), 1.0)

    a_n, a_e = pn - cn, pe - ce
    un, ue, dist = _unit(a_n, a_e)
    vun, vue, vlen = _unit(vn, ve)
    near = dist <= 0.1
    un = np.where(near, np.where(vlen >= 0.1, vun, np.cos(yaw)), un)
    ue = np.where(near, np.where(vlen >= 0.1, vue, np.sin(yaw)), ue)

    xvel_cap = _cross(un, ue, vn, ve)
    lvel_cap = -(vn * un + ve * ue)
    nu = np.arctan2(xvel_cap, lvel_cap)
    nu = _indecision(nu, last_nu, _bearing_off(pn, pe, cn, ce, yaw))
    acc_cap = _l1_accel(nu, gs, period_s, damping)

    err = dist - radius_m
    pd = err * kx - lvel_cap * kv
    v_tan = xvel_cap * direction
    pd = np.where((lvel_cap < 0.0) & (v_tan < 0.0), np.maximum(pd, 0.0), pd)
    centripetal = v_tan * v_tan / np.maximum(0.5 * radius_m, radius_m + err)
    acc_circ = direction * (pd + centripetal)

    capture = (err > 0.0) & (direction * acc_cap < direction * acc_circ)
    return np.where(capture, acc_cap, acc_circ), nu
