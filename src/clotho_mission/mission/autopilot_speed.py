"""How an autopilot turns a DO_CHANGE_SPEED into airspeed, and how often it sequences waypoints,
from its source (pure). The as-commanded check (:mod:`clotho_mission.mission.as_flown`) uses it.

Speed response (ArduPlane, libraries/AP_TECS/AP_TECS.cpp): ``AP_TECS::_update_speed_demand``
rate-limits the true-airspeed demand by the energy the airframe can trade,

    velRateMax = 0.5 * _STEdot_max / _TAS_state,   _STEdot_max =  TECS_CLMB_MAX * g
    velRateMin = 0.5 * _STEdot_min / _TAS_state,   _STEdot_min = -TECS_SINK_MIN * g

(``_update_STE_rate_lim``; "use 50% of maximum energy rate to allow margin for total energy
controller"). Defaults TECS_CLMB_MAX = 5 m/s, TECS_SINK_MIN = 2 m/s, so at 18 m/s the demand
rises at most 1.36 m/s^2 and falls at most 0.54 m/s^2 (0.98 / 0.39 m/s^2 at 25 m/s): an
airspeed step is flown as a ramp whose rate falls with speed, dv/dt = k / v, i.e. v^2 changes
linearly in time. Newer ArduPlane (2025) decelerates faster: it interpolates the limit between
0.9 * TECS_SINK_MIN * g / TAS_cruise and 0.9 * TECS_SINK_MAX * g / TAS_max; the slower, older
limit is used here. There is no TECS_ACC_MAX parameter in either version.

Delay: a DO_CHANGE_SPEED after waypoint k runs in the mission update that completes k
(``AP_Mission::update`` starts the DO items up to the next NAV item right after the NAV item
is verified), i.e. up to one navigation period late. TECS's energy loop then follows the
rate-limited demand with its own lag (TECS_TIME_CONST, 5 s), which the source does not turn into
a number; a measured model (mission/speed_response.py, from SITL) replaces :data:`ARDUPLANE`
where it exists.

Sequencing: ArduPlane runs ``Plane::navigate`` (hence ``ModeAuto::navigate`` ->
``AP_Mission::update``) at 10 Hz (ArduPlane/Plane.cpp scheduler table, ``SCHED_TASK(navigate,
10, ...)``), and each update verifies only the current NAV command: at most one waypoint
completes per update. PX4's navigator checks ``MissionBlock::is_mission_item_reached`` once per
navigator cycle, also one item at a time; its rate was not read, so the ArduPlane period is
used for both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

#: standard gravity (m/s^2), as AP_TECS's GRAVITY_MSS
G_MS2 = 9.80665
#: ArduPlane's navigation / mission update period (s): SCHED_TASK(navigate, 10 Hz)
ARDUPLANE_NAV_PERIOD_S = 0.1


class SpeedResponseLike(Protocol):
    """What the as-commanded check needs of a speed-response model (this module's, or one
    measured in SITL): the rate limits at a true airspeed and the delay before a change starts."""

    @property
    def delay_s(self) -> float: ...

    def accel_max_ms2(self, tas_ms: float) -> float: ...

    def decel_max_ms2(self, tas_ms: float) -> float: ...


@dataclass(frozen=True)
class AutopilotSpeedModel:
    """Rate-limited airspeed response to a step (TECS), after a fixed delay.

    ``climb_max_ms`` / ``sink_min_ms`` are TECS_CLMB_MAX / TECS_SINK_MIN; ``energy_margin`` the
    0.5 of ``_update_speed_demand``; ``delay_s`` the time from the waypoint to the start of
    the speed change; ``nav_period_s`` the mission update period.
    """

    climb_max_ms: float = 5.0
    sink_min_ms: float = 2.0
    energy_margin: float = 0.5
    delay_s: float = ARDUPLANE_NAV_PERIOD_S
    nav_period_s: float = ARDUPLANE_NAV_PERIOD_S

    @property
    def accel_k(self) -> float:
        """k of dv/dt = k / v when speeding up (m^2/s^3)."""
        return self.energy_margin * self.climb_max_ms * G_MS2

    @property
    def decel_k(self) -> float:
        """k of dv/dt = -k / v when slowing down (m^2/s^3)."""
        return self.energy_margin * self.sink_min_ms * G_MS2

    def accel_max_ms2(self, tas_ms: float) -> float:
        """Largest rate of airspeed increase at ``tas_ms`` (m/s^2)."""
        return self.accel_k / max(tas_ms, 1.0)

    def decel_max_ms2(self, tas_ms: float) -> float:
        """Largest rate of airspeed decrease at ``tas_ms`` (m/s^2, positive)."""
        return self.decel_k / max(tas_ms, 1.0)

    def ramp(self, v0_ms: float, v1_ms: float) -> tuple[float, float]:
        """(duration s, distance m) of the ramp from ``v0_ms`` to ``v1_ms``: with
        d(v^2)/dt = 2k it takes |v1^2 - v0^2| / 2k and covers |v1^3 - v0^3| / 3k."""
        k = self.accel_k if v1_ms > v0_ms else self.decel_k
        return abs(v1_ms**2 - v0_ms**2) / (2 * k), abs(v1_ms**3 - v0_ms**3) / (3 * k)

    def speed_after(self, v0_ms: float, v1_ms: float, t_s: float) -> float:
        """Airspeed ``t_s`` into the ramp from ``v0_ms`` towards ``v1_ms``."""
        k = self.accel_k if v1_ms > v0_ms else -self.decel_k
        v = math.sqrt(max(v0_ms * v0_ms + 2 * k * t_s, 0.0))
        return min(v, v1_ms) if v1_ms > v0_ms else max(v, v1_ms)

    def min_waypoint_spacing_m(self, speed_ms: float, acceptance_radius_m: float) -> float:
        """Shortest leg into a waypoint the autopilot still flies as a leg at ``speed_ms``:
        :data:`SPACING_UPDATES` navigation periods of flight plus the waypoint's acceptance
        radius (see :mod:`clotho_mission.mission.as_flown` for the reason)."""
        return SPACING_UPDATES * speed_ms * self.nav_period_s + acceptance_radius_m


#: navigation periods a leg must last (one to notice the previous waypoint late, one to load
#: this one, one to steer along it before it is reached)
SPACING_UPDATES = 3

#: ArduPlane with default TECS parameters, as read from the source
ARDUPLANE = AutopilotSpeedModel()


def flyable_accel_bounds(model: AutopilotSpeedModel, max_speed_ms: float) -> tuple[float, float]:
    """(min, max) constant acceleration bounds (m/s^2) the airframe meets at every speed up to
    ``max_speed_ms`` (the rate limits fall with speed, so they are taken there)."""
    return -model.decel_max_ms2(max_speed_ms), model.accel_max_ms2(max_speed_ms)
