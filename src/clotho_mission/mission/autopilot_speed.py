"""How an autopilot turns a DO_CHANGE_SPEED into airspeed, and how often it sequences waypoints
(pure). The as-commanded check (:mod:`clotho_mission.mission.as_flown`) uses it.

Speed response (ArduPlane 4.7, libraries/AP_TECS/AP_TECS.cpp ``_update_speed_demand``): the
airspeed demand ramps up at ``0.5 * TECS_CLMB_MAX * g / TAS`` and down at
``0.9 * TECS_SINK_MIN * g / TAS_cruise`` below cruise, rising linearly to
``0.9 * TECS_SINK_MAX * g / TAS_max`` at AIRSPEED_MAX — the law of
:class:`clotho_mission.mission.speed_response.TecsSpeedLimits`, which matched TECS's logged demand
in SITL to 0.01 m/s^2 (sitl_tests/test_sitl_speed_response.py). The airspeed does not follow that
ramp with one lag: speeding up, the pitch trades height for speed at once and overshoots;
slowing down, the throttle integrator and TECS's speed-trim integrator hold the speed up
(:mod:`clotho_mission.mission.tecs_loop`, the closed loop that predicts SITL's steps within
0.8 s). The model here flies the ramp after a delay per direction, chosen to minimise the worst
along-track error against the closed loop over 10 steps and 6 ramps (0.9 m/s^2 up, 0.35 down,
as 2-s DO_CHANGE_SPEED stretches) between 14 and 25 m/s: 0.5 s speeding up, 2.7 s slowing
down, worst 8.3 m; one delay of 2.1 s for both was off by up to 20.7 m. (Older
ArduPlane, before 2025, slowed at 0.5 * TECS_SINK_MIN * g / TAS.)

Sequencing: ArduPlane runs ``Plane::navigate`` (hence ``ModeAuto::navigate`` ->
``AP_Mission::update``) at 10 Hz (ArduPlane/Plane.cpp scheduler table, ``SCHED_TASK(navigate,
10, ...)``), and each update verifies only the current NAV command: at most one waypoint
completes per update. PX4's navigator checks ``MissionBlock::is_mission_item_reached`` once per
navigator cycle, also one item at a time; its rate was not read, so the ArduPlane period is
used for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from clotho_mission.mission.speed_response import TecsSpeedLimits

#: ArduPlane's navigation / mission update period (s): SCHED_TASK(navigate, 10 Hz)
ARDUPLANE_NAV_PERIOD_S = 0.1


#: distance-equivalent delays of ArduPlane's response behind TECS's demand ramp (module docstring)
ARDUPLANE_DELAY_UP_S = 0.5
ARDUPLANE_DELAY_DOWN_S = 2.7


class SpeedResponseLike(Protocol):
    """What the as-commanded check needs of a speed-response model (this module's, or one
    measured in SITL): the rate limits at a true airspeed and the delay before a change starts."""

    def delay_for_s(self, up: bool) -> float: ...

    def accel_max_ms2(self, tas_ms: float) -> float: ...

    def decel_max_ms2(self, tas_ms: float) -> float: ...


@dataclass(frozen=True)
class AutopilotSpeedModel:
    """TECS's rate-limited airspeed response to a step, after ``delay_up_s`` speeding up and
    ``delay_down_s`` slowing down (module docstring); ``nav_period_s`` is the mission update
    period."""

    limits: TecsSpeedLimits = TecsSpeedLimits()
    delay_up_s: float = ARDUPLANE_DELAY_UP_S
    delay_down_s: float = ARDUPLANE_DELAY_DOWN_S
    nav_period_s: float = ARDUPLANE_NAV_PERIOD_S

    def delay_for_s(self, up: bool) -> float:
        """From the waypoint that issues a speed change to the start of its ramp (s)."""
        return self.delay_up_s if up else self.delay_down_s

    def accel_max_ms2(self, tas_ms: float) -> float:
        """Largest rate of airspeed increase at ``tas_ms`` (m/s^2)."""
        return self.limits.accel_up_ms2(max(tas_ms, 1.0))

    def decel_max_ms2(self, tas_ms: float) -> float:
        """Largest rate of airspeed decrease at ``tas_ms`` (m/s^2, positive)."""
        return self.limits.accel_down_ms2(max(tas_ms, 1.0))

    def step_timing(self, v_from_ms: float, v_to_ms: float) -> tuple[float, float]:
        """(delay s, constant rate m/s^2) of one speed step: the delay of its direction, then
        the rate that covers the step in the time TECS's ramp takes (TecsSpeedLimits.ramp_s)."""
        ramp_s = self.limits.ramp_s(v_from_ms, v_to_ms)
        rate = abs(v_to_ms - v_from_ms) / max(ramp_s, 1e-6)
        return self.delay_for_s(v_to_ms > v_from_ms), max(rate, 1e-6)

    def min_waypoint_spacing_m(self, speed_ms: float, acceptance_radius_m: float) -> float:
        """Shortest leg into a waypoint the autopilot still flies as a leg at ``speed_ms``:
        :data:`SPACING_UPDATES` navigation periods of flight plus the waypoint's acceptance
        radius (see :mod:`clotho_mission.mission.as_flown` for the reason)."""
        return SPACING_UPDATES * speed_ms * self.nav_period_s + acceptance_radius_m


#: navigation periods a leg must last (one to notice the previous waypoint late, one to load
#: this one, one to steer along it before it is reached)
SPACING_UPDATES = 3

#: ArduPlane with plane.parm's TECS parameters (the law from the source, the delays from the
#: closed loop that predicts SITL)
ARDUPLANE = AutopilotSpeedModel()


def flyable_accel_bounds(model: AutopilotSpeedModel, max_speed_ms: float) -> tuple[float, float]:
    """(min, max) constant acceleration bounds (m/s^2) the airframe meets at every speed up to
    ``max_speed_ms`` (the rate limits fall with speed, so they are taken there)."""
    return -model.decel_max_ms2(max_speed_ms), model.accel_max_ms2(max_speed_ms)
