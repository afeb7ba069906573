"""The batched L1 release integration flies every leg exactly as the one-leg loop did.

``reference_fly`` below is the release model's time-step loop as it stood before the integration
was batched over legs (flight/l1_batch.py): one hold's release points at a time, kept here as the
plain reference (with the law as corrected since: Nu1 + Nu2 not wrapped, the indecision rule's
bearing condition, the bank lagged rather than the turn rate). Every batched leg must give the same passage times and the same positions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from clotho_mission.flight.l1_batch import ReleaseLeg, fly_legs
from clotho_mission.flight.release_model import (
    PursuitModel,
    release_tracks,
    time_to_pass,
)

FloatArray = NDArray[np.float64]
G_MS2 = 9.80665
INDECISION_NU = 0.9 * math.pi
#: the trajectories agree to this (m); a reordered operation would show as ~1e-12, a changed one
#: as metres
TOL_M = 1e-9


def reference_fly(
    east_m: FloatArray | float,
    north_m: FloatArray | float,
    heading_rad: FloatArray | float,
    speed_ms: FloatArray | float,
    target: tuple[float, float],
    model: PursuitModel,
    turn_rate0: FloatArray | float,
    track_from: tuple[float, float] | None,
    record: bool = False,
    wind: tuple[float, float] = (0.0, 0.0),
) -> tuple[FloatArray, list[FloatArray]]:
    """The release model's L1 integration as it was before batching (one leg at a time)."""
    e, n, psi, v, w = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (east_m, north_m, heading_rad, speed_ms, turn_rate0))
    )
    e, n, psi, v, w = (x.astype(float).ravel().copy() for x in (e, n, psi, v, w))
    te, tn = target
    ab = (0.0, 0.0)
    if track_from is not None:
        length = math.hypot(te - track_from[0], tn - track_from[1])
        ab = ((te - track_from[0]) / length, (tn - track_from[1]) / length)
    dt = model.dt_s
    we, wn = float(wind[0]), float(wind[1])
    w_pursuit = model.max_pursuit_rate
    bank = math.radians(model.bank_max_deg)
    phi = np.arctan(w * np.maximum(v, 0.1) / G_MS2)
    # a passage is a local minimum closer than the pursuit's turn radius (three times that when
    # tracking a line, which the aircraft may still be joining when it passes A)
    top = np.maximum(v + math.hypot(we, wn), 0.1)
    capture = np.maximum(top / w_pursuit, 5.0) * (1.0 if track_from is None else 3.0)
    # the loiter's own Nu is about +-90 deg (tangent to the circle): no latch at the first step
    last_nu = np.zeros(e.shape)
    alpha = 1.0 if model.roll_tau_s <= 0 else 1.0 - math.exp(-dt / model.roll_tau_s)
    result = np.full(e.shape, np.nan)
    d_prev2 = np.full(e.shape, np.inf)
    d_prev = np.hypot(te - e, tn - n)
    track: list[FloatArray] = [np.stack([e, n], axis=1)] if record else []
    active = np.ones(e.shape, dtype=bool)
    steps = int(model.max_time_s / dt)
    for k in range(1, steps + 1):
        # the ground velocity: L1 steers the ground course (in still air, the heading)
        ge, gn = v * np.cos(psi) + we, v * np.sin(psi) + wn
        ground = np.maximum(np.hypot(ge, gn), 0.1)
        course = psi if we == 0.0 and wn == 0.0 else np.arctan2(gn, ge)
        if track_from is None:
            bearing = np.arctan2(tn - n, te - e)
            nu = (bearing - course + math.pi) % (2 * math.pi) - math.pi
        else:
            nu = _reference_track_nu(e, n, course, ground, track_from, ab, model)
        # AP_L1_Control::_prevent_indecision: pointing away (|Nu| > 0.9 pi now and before, the
        # yaw more than 120 deg off the bearing to the target) and Nu changed sign: keep turning
        # the way it was decided (the roll lag would otherwise carry the aircraft across the
        # flip and the turn would reverse)
        off = (np.arctan2(tn - n, te - e) - psi + math.pi) % (2 * math.pi) - math.pi
        flip = (np.abs(nu) > INDECISION_NU) & (np.abs(last_nu) > INDECISION_NU) & (nu * last_nu < 0)
        nu = np.where(flip & (np.abs(off) > math.radians(120.0)), last_nu, nu)
        last_nu = nu
        nu = np.clip(nu, -math.pi / 2, math.pi / 2)
        # the bank follows atan(a / g) within the roll limit; the turn rate is g tan(phi) / V
        phi_cmd = np.clip(np.arctan(w_pursuit * ground * np.sin(nu) / G_MS2), -bank, bank)
        phi = phi + alpha * (phi_cmd - phi)
        w = G_MS2 * np.tan(phi) / np.maximum(v, 0.1)
        # midpoint step of the unicycle (exact for a constant turn rate over dt, to O(dt^3)),
        # carried by the wind
        mid = psi + 0.5 * w * dt
        e = e + (v * np.cos(mid) + we) * dt
        n = n + (v * np.sin(mid) + wn) * dt
        psi = psi + w * dt
        d = np.hypot(te - e, tn - n)
        if record:
            track.append(np.stack([e, n], axis=1))
        # the passage is the local minimum of the distance reached *on the way in* (closer than
        # the pursuit's own turn radius): moving away at first, before the turn, is not one
        passed = active & (d > d_prev) & (d_prev < d_prev2) & (d_prev < capture)
        if passed.any():
            # parabola through (k-2, k-1, k) distances: vertex offset from step k-1
            d0, d1, d2 = d_prev2[passed], d_prev[passed], d[passed]
            curvature = d0 - 2 * d1 + d2
            offset = np.where(
                curvature > 1e-12, 0.5 * (d0 - d2) / np.maximum(curvature, 1e-12), 0.0
            )
            result[passed] = (k - 1 + np.clip(offset, -1.0, 1.0)) * dt
            active &= ~passed
            if not active.any():
                break
        d_prev2, d_prev = d_prev, d
    return result + model.lag_s, track


def _reference_track_nu(
    e: FloatArray,
    n: FloatArray,
    psi: FloatArray,
    v: FloatArray,
    start: tuple[float, float],
    ab: tuple[float, float],
    model: PursuitModel,
) -> FloatArray:
    """L1's Nu (ENU: + = turn counter-clockwise) for the leg from ``start`` along unit ``ab``."""
    l1 = model.l1_damping * model.l1_period_s * v / math.pi
    ae, an = e - start[0], n - start[1]
    wpa = np.hypot(ae, an)
    along = ae * ab[0] + an * ab[1]
    # behind the leg's start by more than 45 deg and farther than L1: fly to the start first
    to_start = (wpa > l1) & (along < -0.7071 * np.maximum(wpa, 1.0))
    nu_start = (np.arctan2(-an, -ae) - psi + math.pi) % (2 * math.pi) - math.pi
    ve, vn = np.cos(psi), np.sin(psi)
    nu2 = np.arctan2(ve * ab[1] - vn * ab[0], ve * ab[0] + vn * ab[1])  # velocity to track
    xtrack = ae * ab[1] - an * ab[0]  # > 0: right of the track, turn left
    nu1 = np.arcsin(np.clip(xtrack / np.maximum(l1, 0.1), -0.7071, 0.7071))
    nu_track = nu1 + nu2  # not wrapped, as AP_L1_Control adds them
    return np.where(to_start, nu_start, nu_track)


def _circle(centre, radius, clockwise, speed, phases=16):
    angle = np.linspace(0.0, 2 * math.pi, phases, endpoint=False)
    sense = -1.0 if clockwise else 1.0
    return (
        centre[0] + radius * np.cos(angle),
        centre[1] + radius * np.sin(angle),
        angle + sense * math.pi / 2,
        speed,
        sense * speed / radius,
    )


#: holds of different sizes, senses, speeds and geometries, each released into its own A
HOLDS = [
    ((-400.0, 0.0), 120.0, True, 20.0, (0.0, 0.0)),
    ((1500.0, -300.0), 240.0, False, 23.0, (2100.0, 500.0)),
    ((-900.0, 2500.0), 240.0, True, 18.0, (-400.0, 1600.0)),
    ((300.0, 300.0), 320.0, False, 25.0, (300.0, -900.0)),
    ((0.0, 0.0), 80.0, True, 16.0, (-2200.0, -200.0)),
]


def _legs(track: bool) -> list[ReleaseLeg]:
    out = []
    for centre, radius, cw, speed, a in HOLDS:
        e, n, psi, v, w = _circle(centre, radius, cw, speed)
        out.append(ReleaseLeg(e, n, psi, v, a, w, centre if track else None))
    return out


@pytest.mark.parametrize("track", [True, False], ids=["tracking the line", "pure pursuit"])
@pytest.mark.parametrize("wind", [(0.0, 0.0), (-6.0, 2.5)], ids=["still air", "wind"])
@pytest.mark.parametrize("dt", [0.05, 0.2])
def test_batched_legs_fly_exactly_as_each_leg_alone(track, wind, dt):
    model = PursuitModel(dt_s=dt, lag_s=0.3)
    legs = _legs(track)
    batched = fly_legs(legs, model, wind, record=True)
    for leg, (t_batch, xy_batch) in zip(legs, batched):
        t_ref, rows = reference_fly(
            leg.east_m, leg.north_m, leg.heading_rad, leg.speed_ms, leg.target, model,
            leg.turn_rate0, leg.track_from, record=True, wind=wind,
        )  # fmt: skip
        xy_ref = np.stack(rows, axis=0)
        assert np.all(np.isfinite(t_ref))  # every release passes A: the comparison means something
        np.testing.assert_allclose(t_batch, t_ref, rtol=0, atol=1e-9)
        assert xy_batch is not None and xy_batch.shape == xy_ref.shape
        assert np.max(np.abs(xy_batch - xy_ref)) <= TOL_M


def test_release_model_entry_points_match_the_reference():
    """time_to_pass and release_tracks (one leg, mixed shapes, lag) as before."""
    model = PursuitModel(lag_s=0.7)
    (centre, radius, cw, speed, a) = HOLDS[1]
    e, n, psi, v, w = _circle(centre, radius, cw, speed, phases=36)
    ref_t, ref_rows = reference_fly(e, n, psi, v, a, model, w, centre, record=True)
    np.testing.assert_allclose(
        time_to_pass(e, n, psi, v, a, model, turn_rate0=w, track_from=centre), ref_t,
        rtol=0, atol=1e-9,
    )  # fmt: skip
    t, xy = release_tracks(e, n, psi, v, a, model, turn_rate0=w, track_from=centre)
    np.testing.assert_allclose(t, ref_t - model.lag_s, rtol=0, atol=1e-9)
    assert np.max(np.abs(xy - np.stack(ref_rows, axis=0))) <= TOL_M
    # a scalar start state, pure pursuit
    t1 = time_to_pass(-500.0, 200.0, 0.3, 21.0, (0.0, 0.0), model)
    ref1, _ = reference_fly(-500.0, 200.0, 0.3, 21.0, (0.0, 0.0), model, 0.0, None)
    np.testing.assert_allclose(t1, ref1, rtol=0, atol=1e-9)


def test_a_leg_that_never_passes_is_flown_to_the_horizon_in_a_batch():
    """A state that cannot pass A within max_time_s (NaN) does not cut its batch-mates short."""
    model = PursuitModel(dt_s=0.2, max_time_s=30.0)
    legs = _legs(True)[:2] + [
        ReleaseLeg(-5000.0, 0.0, math.pi, 20.0, (0.0, 0.0), 0.0, (-6000.0, 0.0))
    ]
    batched = fly_legs(legs, model, record=True)
    for leg, (t_batch, xy_batch) in zip(legs, batched):
        t_ref, rows = reference_fly(
            leg.east_m, leg.north_m, leg.heading_rad, leg.speed_ms, leg.target, model,
            leg.turn_rate0, leg.track_from, record=True,
        )  # fmt: skip
        np.testing.assert_array_equal(np.isnan(t_batch), np.isnan(t_ref))
        np.testing.assert_allclose(t_batch, t_ref, rtol=0, atol=1e-9, equal_nan=True)
        assert xy_batch is not None and xy_batch.shape == np.stack(rows).shape
    assert np.isnan(batched[2][0]).all()
