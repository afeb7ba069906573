"""The closed speed loop (TECS + pitch controller on SIM_Plane) against ArduPlane SITL's figures.

The measured figures come from two SITL flights of sitl_tests/test_sitl_speed_response.py
(plane.parm, 150 m AMSL, still air; speed-up x10 and x1, which agreed to 0.15 s): the throttle
TECS logged once settled at each speed (dataflash TECS.th) and the time each step took to reach
its new speed within 0.5 m/s (VFR_HUD airspeed). The model takes none of them as input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.mission.airspeed import density_kgm3, eas_to_tas_factor
from clotho_mission.mission.as_flown import CommandedRoute, speed_profile, time_at_distance
from clotho_mission.mission.autopilot_speed import ARDUPLANE
from clotho_mission.mission.tecs_loop import SimPlane, fly_speed_schedule, reach_time_s

ALT_AMSL_M = 150.0
#: EAS (m/s) -> throttle TECS held once settled there in SITL (TECS.th, +-0.01 over 10 s)
SITL_SETTLED_THROTTLE = {14.0: 0.19, 18.0: 0.32, 22.0: 0.49, 24.0: 0.57}
#: the commands of the SITL flight: 18 m/s, then a step every 35 s
SPEEDS_MS = (18.0, 24.0, 14.0, 22.0, 18.0)
STEP_S = 35.0
#: time to reach the new speed within 0.5 m/s in SITL (mean of the two flights)
SITL_REACH_S = {1: 8.19, 2: 17.12, 3: 8.56, 4: 8.16}
REACH_TOLERANCE_S = 1.0


@pytest.mark.parametrize("eas_ms", sorted(SITL_SETTLED_THROTTLE))
def test_the_airframe_needs_the_throttle_sitl_settled_at(eas_ms: float) -> None:
    rho = float(density_kgm3(ALT_AMSL_M))
    _, throttle, _ = SimPlane().trim(eas_ms * eas_to_tas_factor(ALT_AMSL_M), rho)
    assert throttle == pytest.approx(SITL_SETTLED_THROTTLE[eas_ms], abs=0.03)


@pytest.fixture(scope="module")
def flown() -> tuple[np.ndarray, np.ndarray]:
    schedule = [(STEP_S * k, v) for k, v in enumerate(SPEEDS_MS)]
    t, _, eas = fly_speed_schedule(schedule, STEP_S * len(SPEEDS_MS), ALT_AMSL_M)
    return t, eas


def test_the_loop_holds_each_commanded_speed(flown: tuple[np.ndarray, np.ndarray]) -> None:
    """Over the last 5 s of each step the mean EAS is the command (SITL's was within 0.26 m/s;
    at 14 m/s both limit-cycle, SITL by +-0.25 m/s, the model by +-0.5)."""
    t, eas = flown
    for k, v in enumerate(SPEEDS_MS):
        settled = (t >= STEP_S * (k + 1) - 5.0) & (t < STEP_S * (k + 1))
        assert abs(eas[settled].mean() - v) < 0.3, (v, eas[settled].mean())


@pytest.mark.parametrize(
    "step",
    [
        pytest.param(1, id="18-24"),
        pytest.param(2, id="24-14"),
        pytest.param(3, id="14-22"),
        pytest.param(4, id="22-18"),
    ],
)
def test_each_step_reaches_its_speed_when_sitl_did(
    flown: tuple[np.ndarray, np.ndarray], step: int
) -> None:
    t, eas = flown
    reach = reach_time_s(t, eas, STEP_S * step, SPEEDS_MS[step])
    assert abs(reach - SITL_REACH_S[step]) <= REACH_TOLERANCE_S, reach


@pytest.mark.parametrize(
    ("v0", "v1"),
    [(18.0, 24.0), (24.0, 14.0), (14.0, 22.0), (22.0, 18.0), (25.0, 14.0), (14.0, 25.0)],
)
def test_the_as_commanded_response_keeps_the_closed_loop_s_distance(v0: float, v1: float) -> None:
    """The rate-limit model the as-commanded check flies (TECS's ramp after 0.5 s up, 2.7 s
    down) stays within half the bundled cases' 20 m safety distance along track of the closed
    loop over 40 s after a speed step (one delay of 2.1 s for both was off by up to 19 m)."""
    e2t = eas_to_tas_factor(ALT_AMSL_M)
    t, tas, _ = fly_speed_schedule([(0.0, v0 / e2t), (10.0, v1 / e2t)], 50.0, ALT_AMSL_M)
    s_loop = np.concatenate([[0.0], np.cumsum(0.5 * (tas[1:] + tas[:-1]) * np.diff(t))])
    x_step = float(np.interp(10.0, t, s_loop))
    route = CommandedRoute(
        east_m=np.array([0.0, x_step, 5000.0]),
        north_m=np.zeros(3),
        up_m=np.full(3, 100.0),
        initial_speed_ms=v0,
        speed_from_vertex_ms=np.array([math.nan, v1, math.nan]),
    )
    profile = speed_profile(route, None, ARDUPLANE)
    after = t >= 10.0
    t_model = time_at_distance(profile, s_loop[after])
    assert np.max(np.abs(t_model - t[after])) * max(v0, v1) <= 10.0
