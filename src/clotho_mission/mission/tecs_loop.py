"""ArduPlane's closed speed loop, flown on SITL's plane model: TECS and the pitch controller
ported from the source, the airframe from SIM_Plane's coefficients (pure).

Why a closed loop: the airspeed does not follow TECS's demand ramp (``_update_speed_demand``,
:class:`clotho_mission.mission.speed_response.TecsSpeedLimits`) with one lag. TECS's throttle
feed-forward assumes TRIM_THROTTLE (50 %) at every speed, while the airframe needs its drag's
worth of thrust: 0.57 at 24 m/s, 0.48 at 22, 0.33 at 18, 0.21 at 14 (SIM_Plane: CD = CD0 +
CL^2 / (pi e AR), thrust = throttle * m g / 0.7). The difference is carried by the throttle
integrator (TECS_INTEG_GAIN), which winds at ``0.3 * STE_error / (TECS_TIME_CONST * K)``, and in
the meantime by a total-energy error, i.e. a speed that lags the demand. The slow-down is not
bounded by idle-throttle drag: in SITL the throttle never went below 16 % (THR_MIN 0). Below
cruise the pitch trim moves too: SIM_Plane's centre of lift sits 0.15 m behind the centre of
gravity, so the elevator trim grows as 1/v^2 (-1.5 deg at 24 m/s, +6.2 deg at 14), and the pitch
controller's integrator takes seconds to follow (AP_PitchController's rate PID, plane.parm).

And the large slow-down is slower still because of TECS's speed-trim integrator
(``_integKE``, in the pitch law): after the climb-out it sits near its upper limit,
``0.25 (pitch_max - pitch_min) TAS g`` (22.5 of 27 logged in SITL before the first step), and as
the speed falls that limit falls with it, dragging the integrator and the pitch demand down with
the speed: less kinetic energy goes into height, and the speed follows the demand ramp about
1.7 m/s behind. Started with that integrator at 0, the same loop reaches 14 m/s 1.3 s sooner.

This module flies a DO_CHANGE_SPEED schedule through those loops: TECS at 50 Hz as in
libraries/AP_TECS/AP_TECS.cpp (speed demand rate limits, energies, the pitch law on the energy
balance with its two integrators, the throttle law with its feed-forward, damping, integrator and
slew limit), the pitch rate PID of APM_Control/AP_FW_Controller.cpp (speed scaler
SCALING_SPEED / EAS, 3 Hz target and 12 Hz derivative filters), SITL's servo lag
(SIM_SERVO_SPEED as a 1-pole filter, libraries/SITL/ServoModel.cpp) and a longitudinal rigid body
with SIM_Plane's lift, drag and pitching moment (its unit inertia and CG offset), integrated at
500 Hz. The height demand is constant (a level leg); the airspeed measurement is ideal. Against
SITL (sitl_tests/test_sitl_speed_response.py) it reaches each new speed within 0.8 s of the flight.
Where it differs: at 14 m/s both limit-cycle in pitch, SITL's airspeed by +-0.25 m/s and this
loop's by +-0.5 (without the servo lag it does not, and reaches 14 m/s 1 s later).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition
from clotho_mission.mission.airspeed import density_kgm3

FloatArray = NDArray[np.float64]

#: ISA sea-level density (AP_Baro's SSL_AIR_DENSITY)
RHO0_KGM3 = 1.225


@dataclass(frozen=True)
class TecsTuning:
    """ArduPlane's TECS and pitch-controller parameters (plane.parm's values; SI, angles rad)."""

    time_const_s: float = 5.0  # TECS_TIME_CONST
    thr_damp: float = 0.5  # TECS_THR_DAMP
    integ_gain: float = 0.3  # TECS_INTEG_GAIN
    ptch_damp: float = 0.3  # TECS_PTCH_DAMP
    spd_weight: float = 1.0  # TECS_SPDWEIGHT
    clmb_max_ms: float = 5.0  # TECS_CLMB_MAX
    sink_min_ms: float = 2.0  # TECS_SINK_MIN
    sink_max_ms: float = 5.0  # TECS_SINK_MAX
    vert_acc_ms2: float = 7.0  # TECS_VERT_ACC
    pitch_max_rad: float = math.radians(15.0)  # TECS_PITCH_MAX
    pitch_min_rad: float = math.radians(-20.0)  # PTCH_LIM_MIN_DEG (TECS_PITCH_MIN 0)
    airspeed_cruise_ms: float = 22.0  # AIRSPEED_CRUISE (EAS)
    airspeed_min_ms: float = 10.0  # AIRSPEED_MIN
    airspeed_max_ms: float = 30.0  # AIRSPEED_MAX
    trim_throttle: float = 0.5  # TRIM_THROTTLE / 100
    thr_slew_per_s: float = 1.0  # THR_SLEWRATE / 100
    ptch_tconst_s: float = 0.25  # PTCH2SRV_TCONST
    rate_p: float = 0.15  # PTCH_RATE_P
    rate_i: float = 0.11  # PTCH_RATE_I
    rate_d: float = 0.007265  # PTCH_RATE_D
    rate_ff: float = 0.595723  # PTCH_RATE_FF
    rate_imax: float = 0.666  # PTCH_RATE_IMAX
    rate_rmax_deg_s: float = 90.0  # PTCH2SRV_RMAX_UP / _DN
    scaling_speed_ms: float = 15.0  # SCALING_SPEED
    servo_speed_s: float = 0.14  # SIM_SERVO_SPEED: SITL's servos are a 1-pole lag of this (s)


@dataclass(frozen=True)
class SimPlane:
    """SIM_Plane's default airframe (libraries/SITL/SIM_Plane.h, last_letter's Skywalker)."""

    mass_kg: float = 2.0
    hover_throttle: float = 0.7  # thrust = throttle * m g / hover_throttle
    s_m2: float = 0.45
    b_m: float = 1.88
    c_m: float = 0.24
    c_lift_0: float = 0.56
    c_lift_a: float = 6.9
    oswald: float = 0.9
    c_drag_p: float = 0.1
    c_m_0: float = 0.045
    c_m_a: float = -0.7
    c_m_q: float = -20.0
    c_m_deltae: float = 1.0
    cg_x_m: float = -0.15
    cg_z_m: float = -0.05

    @property
    def thrust_max_n(self) -> float:
        return self.mass_kg * G_MS2 / self.hover_throttle

    def forces_n(self, tas_ms: float, alpha: float, rho: float) -> tuple[float, float]:
        """(lift, drag) in newtons (below the stall: SIM_Plane's linear lift)."""
        q = 0.5 * rho * tas_ms * tas_ms * self.s_m2
        cl = self.c_lift_0 + self.c_lift_a * alpha
        cd = self.c_drag_p + cl * cl / (math.pi * self.oswald * self.b_m**2 / self.s_m2)
        return q * cl, q * cd

    def moment(self, tas_ms: float, alpha: float, q: float, elevator: float, rho: float) -> float:
        """Pitch acceleration (rad/s^2; SIM_Plane integrates its torque with unit inertia)."""
        lift, drag = self.forces_n(tas_ms, alpha, rho)
        fx = -drag * math.cos(alpha) + lift * math.sin(alpha)
        fz = -drag * math.sin(alpha) - lift * math.cos(alpha)
        qbar_sc = 0.5 * rho * tas_ms * tas_ms * self.s_m2 * self.c_m
        c_mq = self.c_m_q * self.c_m * q / (2.0 * tas_ms)
        aero = qbar_sc * (self.c_m_0 + self.c_m_a * alpha + c_mq + self.c_m_deltae * elevator)
        return aero - self.cg_x_m * fz + self.cg_z_m * fx

    def trim(self, tas_ms: float, rho: float) -> tuple[float, float, float]:
        """(alpha rad, throttle, elevator) of level unaccelerated flight at ``tas_ms``."""
        alpha = 0.0
        thrust = 0.0
        for _ in range(30):  # Newton on L + T sin(a) = m g with T cos(a) = D
            lift, drag = self.forces_n(tas_ms, alpha, rho)
            thrust = drag / math.cos(alpha)
            residual = lift + thrust * math.sin(alpha) - self.mass_kg * G_MS2
            slope = 0.5 * rho * tas_ms * tas_ms * self.s_m2 * self.c_lift_a + thrust
            alpha -= residual / slope
        qbar_sc = 0.5 * rho * tas_ms * tas_ms * self.s_m2 * self.c_m
        elevator = -self.moment(tas_ms, alpha, 0.0, 0.0, rho) / (qbar_sc * self.c_m_deltae)
        return alpha, thrust / self.thrust_max_n, elevator


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def fly_speed_schedule(
    schedule: Sequence[tuple[float, float]],
    duration_s: float,
    alt_amsl_m: float,
    tuning: TecsTuning = TecsTuning(),
    plane: SimPlane = SimPlane(),
    dt_s: float = 0.02,
    substeps: int = 10,
    ke_integrator_fraction: float = 1.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Fly (time s, EAS demand m/s) steps on a level leg from trimmed flight at the first speed.

    TECS's speed-trim integrator (``_integKE``) starts at ``ke_integrator_fraction`` of its upper
    limit, ``0.25 (pitch_max - pitch_min) TAS g``; the energy-balance integrator holds the rest of
    the trim pitch (only their sum is fixed in level flight). Returns (t, TAS, EAS) at the TECS
    rate. ``schedule`` is sorted by time, its first time 0.
    """
    rho = float(density_kgm3(alt_amsl_m))
    e2t = math.sqrt(RHO0_KGM3 / rho)
    tc, tu, g = tuning.time_const_s, tuning, G_MS2
    v = schedule[0][1] * e2t
    alpha, throttle, elevator = plane.trim(v, rho)
    gam = h = q = 0.0
    theta = alpha
    i_thr = throttle - tu.trim_throttle
    i_ke = ke_integrator_fraction * 0.25 * (tu.pitch_max_rad - tu.pitch_min_rad) * v * g
    i_seb = theta * v * g - i_ke
    pid_i = math.radians(elevator * 45.0)  # AC_PID's integrator, radians of 45-degree output
    dem_adj, rate_lpf, veldot_lpf, ste_err_last = v, 0.0, 0.0, 0.0
    last_pitch, last_thr = theta, tu.trim_throttle
    vdot_hist = [0.0] * 5
    tgt_f = err_last = d_f = vdot = 0.0
    elev_out, thr_out = elevator, throttle  # what the servos hold
    ste_max, ste_min, ste_neg = tu.clmb_max_ms * g, -tu.sink_min_ms * g, -tu.sink_max_ms * g
    k_thr = ste_max - ste_min  # K_thr2STE over the 0..1 throttle range
    tas_max, cruise = tu.airspeed_max_ms * e2t, tu.airspeed_cruise_ms * e2t
    n = int(round(duration_s / dt_s))
    out_t, out_v = np.empty(n), np.empty(n)
    k, dt = 0, dt_s
    for i in range(n):
        t = i * dt
        while k + 1 < len(schedule) and t >= schedule[k + 1][0]:
            k += 1
        tas_dem = _clip(schedule[k][1], tu.airspeed_min_ms, tu.airspeed_max_ms) * e2t
        # _update_speed: 5-point average of the along-track acceleration and its low-pass
        vdot_hist = vdot_hist[1:] + [vdot]
        vel_dot = sum(vdot_hist) / 5.0
        lp = dt / (dt + tc)
        veldot_lpf += (vel_dot - veldot_lpf) * lp
        # _update_speed_demand
        up = 0.5 * ste_max / v
        x = _clip((v - cruise) / (tas_max - cruise), 0.0, 1.0)
        down = 0.9 * ste_min / cruise + x * (0.9 * ste_neg / tas_max - 0.9 * ste_min / cruise)
        rate = _clip((tas_dem - dem_adj) / dt, down, up)
        dem_adj += rate * dt
        rate_lpf += (rate - rate_lpf) * lp
        # _update_energies (height demand 0: a level leg)
        ske_dem, ske, spe = 0.5 * dem_adj**2, 0.5 * v * v, h * g
        ske_dot_dem = v * (rate - rate_lpf)
        spe_dot, ske_dot = v * math.sin(gam) * g, v * (vel_dot - veldot_lpf)
        # _update_pitch
        w = tu.spd_weight
        seb_dot_dem = _clip((-ske_dem * w - (spe - ske * w)) / tc, ste_neg, ste_max)
        seb_dot_err = seb_dot_dem - (spe_dot - ske_dot * w)
        total = seb_dot_dem + seb_dot_err * tu.ptch_damp
        gain_inv = v * g
        i_lo = gain_inv * (tu.pitch_min_rad - math.radians(5.0)) - total
        i_hi = gain_inv * (tu.pitch_max_rad + math.radians(5.0)) - total
        delta = _clip(seb_dot_err * tu.integ_gain * dt, -0.1 * (i_hi - i_lo), 0.1 * (i_hi - i_lo))
        unc = (total + i_seb + delta + i_ke) / gain_inv
        if (unc > tu.pitch_max_rad and delta > 0) or (unc < tu.pitch_min_rad and delta < 0):
            i_seb *= 1.0 - lp
            i_ke *= 1.0 - lp
        else:
            i_seb += delta
            i_ke += (ske - ske_dem) * w * dt / tc
        i_seb = _clip(i_seb, i_lo, i_hi)
        ke_lim = 0.25 * (tu.pitch_max_rad - tu.pitch_min_rad) * gain_inv
        i_ke = _clip(i_ke, -ke_lim, ke_lim)
        pitch_dem = _clip((total + i_seb + i_ke) / gain_inv, tu.pitch_min_rad, tu.pitch_max_rad)
        step = dt * tu.vert_acc_ms2 / v
        pitch_dem = last_pitch = _clip(pitch_dem, last_pitch - step, last_pitch + step)
        # _update_throttle_with_airspeed
        ste_err = -spe + ske_dem - ske
        ste_dot_dem = _clip(-spe / tc + ske_dot_dem, ste_min, ste_max)
        ste_err_last = 2 * dt * (ste_dot_dem - spe_dot - ske_dot) + (1 - 2 * dt) * ste_err_last
        k_ste2thr = 1.0 / (tc * k_thr)
        thr = (ste_err + ste_err_last * tu.thr_damp) * k_ste2thr
        thr += tu.trim_throttle + ste_dot_dem / k_thr
        i_thr += ste_err * tu.integ_gain * dt * k_ste2thr
        i_thr = _clip(i_thr, _clip(-thr - 0.1, -0.5, 0.5), _clip(1.1 - thr, -0.5, 0.5))
        slew = dt * tu.thr_slew_per_s
        thr = last_thr = _clip(thr, last_thr - slew, last_thr + slew)
        throttle = _clip(thr + i_thr, 0.0, 1.0)
        # AP_PitchController -> AP_FW_Controller rate PID
        eas = v / e2t
        scale_lo = min(0.5, tu.scaling_speed_ms / (2 * tu.airspeed_max_ms))
        scale_hi = max(2.0, tu.scaling_speed_ms / (0.7 * tu.airspeed_min_ms))
        sc2 = _clip(tu.scaling_speed_ms / eas, scale_lo, scale_hi)
        want = _clip(math.degrees(pitch_dem - theta) / tu.ptch_tconst_s, -tu.rate_rmax_deg_s,
                     tu.rate_rmax_deg_s)  # fmt: skip
        tgt_f += (math.radians(want) * sc2 * sc2 - tgt_f) * dt / (dt + 1 / (2 * math.pi * 3.0))
        err = tgt_f - q * sc2 * sc2
        d_f += ((err - err_last) / dt - d_f) * dt / (dt + 1 / (2 * math.pi * 12.0))
        err_last = err
        pid_i = _clip(pid_i + err * tu.rate_i * dt, -tu.rate_imax, tu.rate_imax)
        out_deg = math.degrees(tu.rate_ff * tgt_f / (sc2 * e2t) + tu.rate_p * err + pid_i)
        elevator = _clip((out_deg + math.degrees(tu.rate_d * d_f)) / 45.0, -1.0, 1.0)
        # SIM_Plane, longitudinal
        hs = dt / substeps
        servo = hs / (hs + tu.servo_speed_s) if tu.servo_speed_s > 0 else 1.0
        for _ in range(substeps):
            elev_out += (elevator - elev_out) * servo
            thr_out += (throttle - thr_out) * servo
            thrust = thr_out * plane.thrust_max_n
            alpha = theta - gam
            lift, drag = plane.forces_n(v, alpha, rho)
            vdot = (thrust * math.cos(alpha) - drag) / plane.mass_kg - g * math.sin(gam)
            gdot = (thrust * math.sin(alpha) + lift) / (plane.mass_kg * v)
            gdot -= g * math.cos(gam) / v
            q += plane.moment(v, alpha, q, elev_out, rho) * hs
            theta += q * hs
            v += vdot * hs
            gam += gdot * hs
            h += v * math.sin(gam) * hs
        out_t[i], out_v[i] = t, v
    return out_t, out_v, out_v / e2t


def reach_time_s(
    t_s: FloatArray, eas_ms: FloatArray, t_cmd_s: float, v_to_ms: float, band_ms: float = 0.5
) -> float:
    """First time after ``t_cmd_s`` (relative to it) the EAS is within ``band_ms`` of ``v_to``."""
    after = t_s >= t_cmd_s
    inside = np.flatnonzero(np.abs(eas_ms[after] - v_to_ms) <= band_ms)
    return float(t_s[after][inside[0]] - t_cmd_s) if inside.size else math.nan
