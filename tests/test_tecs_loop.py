"""The closed speed loop (TECS + pitch controller on SIM_Plane) against ArduPlane SITL's figures.

The measured figures come from two SITL flights of sitl_tests/test_sitl_speed_response.py
(plane.parm, 150 m AMSL, still air; speed-up x10 and x1, which agreed to 0.15 s): the throttle
TECS logged once settled at each speed (dataflash TECS.th) and the time each step took to reach
its new speed within 0.5 m/s (VFR_HUD airspeed). The model takes none of them as input.
"""

from __future__ import annotations

import numpy as np
import pytest

from clotho_mission.mission.airspeed import density_kgm3, eas_to_tas_factor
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
