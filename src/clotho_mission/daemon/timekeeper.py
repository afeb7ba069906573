"""The seam for closed-loop time-keeping: what the daemon hands a controller, and what it gets back.

The controller itself (pure, in ``clotho_mission.control``) is written apart; the daemon only needs
this narrow interface. Its default, :class:`KeepPlannedSpeeds`, commands nothing: the vehicle flies
the DO_CHANGE_SPEED items of its mission, i.e. the plan's open-loop speeds.

To plug a controller in, give :class:`~clotho_mission.daemon.service.Daemon` a ``keeper_factory``:
a callable ``(vehicle_plan, t0_utc_s) -> TimeKeeper``. Every ``time_keeping.period_s`` while the
vehicle flies its route, the daemon calls ``step(state, telemetry, t_s)`` with ``t_s`` the plan
time (seconds since T0: the planned passage of A with the default timed release; with
``release: {mode: simultaneous}`` T0 is the release itself) and sends the returned airspeed, if any, as
MAV_CMD_DO_CHANGE_SPEED (speed type airspeed, param2 exactly as returned: the autopilot's own
convention, ArduPlane's equivalent airspeed; converting from true airspeed is the controller's
job), acknowledged and logged as one JSON line. A step that raises is logged and skipped: the last
command stays in force.
With ``time_keeping.shared_clock`` (:mod:`.clock_link`) ``t_s`` is the fleet's shared
schedule time and the call is ``step(state, telemetry, t_s, rate)`` with that clock's rate
(control.keeper.ScheduleKeeper's signature; the clock reads the keeper's error, reference speed,
deficit and floor, so it needs that keeper). ``state`` is the controller's own immutable value, first from ``initial()``; after a daemon
restart a fresh ``initial()`` is used (the controller must cope with a cold start mid-route).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from clotho_mission.control.telemetry import Telemetry

__all__ = ["KeepPlannedSpeeds", "KeeperFactory", "Telemetry", "TimeKeeper", "keep_planned_speeds"]


class TimeKeeper(Protocol):
    """A pure schedule controller for one vehicle (no I/O, no clock: time comes in ``t_s``)."""

    def initial(self) -> Any:
        """The controller's state before the first step (also after a daemon restart)."""
        ...

    def step(self, state: Any, telemetry: Telemetry, t_s: float) -> tuple[Any, float | None]:
        """The next state and the airspeed to command (m/s, within the vehicle's bounds), or
        None to leave the current command as it is."""
        ...

    def on_item_reached(self, state: Any, reached_seq: int) -> tuple[Any, float | None]:
        """The vehicle completed mission item ``reached_seq``: the next state and an airspeed to
        command at once (its mission's own speed item may just have overwritten the keeper's),
        or None."""
        ...


#: builds a vehicle's keeper from its plan (formats.fleet_plan.VehiclePlan) and T0 (UTC seconds)
KeeperFactory = Callable[[Any, float], TimeKeeper]


class KeepPlannedSpeeds:
    """The default keeper: never commands anything, so the mission's planned speeds are flown."""

    def initial(self) -> None:
        return None

    def step(self, state: Any, telemetry: Telemetry, t_s: float) -> tuple[Any, float | None]:
        return state, None

    def on_item_reached(self, state: Any, reached_seq: int) -> tuple[Any, float | None]:
        return state, None


def keep_planned_speeds(vehicle_plan: Any, t0_utc_s: float) -> TimeKeeper:
    """:data:`KeeperFactory` of :class:`KeepPlannedSpeeds`."""
    return KeepPlannedSpeeds()
