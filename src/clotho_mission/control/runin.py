"""The straight end of a released aircraft's run-in, where its time to A can be kept (pure).

After the release (DO_SET_MISSION_CURRENT to A) ArduPlane flies L1 track following of the line
from the hold centre to A (clotho_mission.flight.release_model explains why): it turns out of the
hold, joins that line and flies it into A. On the line the ground track no longer depends on the
airspeed, so an airspeed change there moves only *when* the aircraft reaches A, not *where* it
flies: the keeper may act there (the whole-flight check occupied that line, whatever the speed),
and not during the turn out of the hold, whose radius grows with the speed.

Progress on the line is a signed arc length that continues the path's: ``s = (p - A) . u``
(negative before A, 0 at A), with ``u`` the line's unit vector from the centre to A, so a schedule
error on the run-in is measured on the same scale as on the route. The keeper's reference on the
line is the one speed that takes the aircraft from where it joined to A at T0, so an early or
late release is taken out over the whole line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: how close to the run-in's commanded airspeed counts as settled (m/s)
SETTLED_MS = 0.5


@dataclass(frozen=True)
class RunInLine:
    """The line from the hold centre to A (ENU m) and when an aircraft counts as on it."""

    a_east_m: float
    a_north_m: float
    centre_east_m: float
    centre_north_m: float
    #: farthest from the line (m) an aircraft is taken to be on it: ArduPlane's L1 holds a
    #: straight leg within a few metres (SITL cross-track 0.5-7 m); 30 m is past any turn-out
    on_line_m: float = 30.0
    #: and its ground course within this of the line's (deg): still turning otherwise
    course_tol_deg: float = 20.0
    #: the airspeed (autopilot convention) the release commands for the run-in when the hold is
    #: flown faster (mission.hold_speed); None: the hold's. The keeper joins the line only once
    #: the airspeed is within :data:`SETTLED_MS` of it: while the aircraft still slows down, a
    #: reference of one speed from the join counts the slow-down (which the release's T0 allowed
    #: for) as being ahead, and a run-in planned near the floor cannot take that out (the
    #: simulated corridor in 10 m/s: the shared clock hastened for it, A 1.1-1.3 s early)
    airspeed_ms: float | None = None

    def settled(self, airspeed_ms: float) -> bool:
        """Whether the airspeed (autopilot convention) is where the run-in's item puts it."""
        return self.airspeed_ms is None or abs(airspeed_ms - self.airspeed_ms) <= SETTLED_MS

    def __post_init__(self) -> None:
        if self.length_m <= 1.0:
            raise ValueError("RunInLine: the hold centre and A coincide")

    @property
    def length_m(self) -> float:
        return math.hypot(self.a_east_m - self.centre_east_m, self.a_north_m - self.centre_north_m)

    @property
    def unit(self) -> tuple[float, float]:
        """The line's direction, centre to A."""
        d = self.length_m
        return (
            (self.a_east_m - self.centre_east_m) / d,
            (self.a_north_m - self.centre_north_m) / d,
        )

    def locate(
        self, east_m: float, north_m: float, ve_ms: float, vn_ms: float
    ) -> tuple[float, float] | None:
        """(s, ground speed along the line) of an aircraft on the line before A, or None when it
        is not (off the line, heading elsewhere, behind the centre, or past A)."""
        ue, un = self.unit
        de, dn = east_m - self.a_east_m, north_m - self.a_north_m
        s = de * ue + dn * un
        cross = abs(de * un - dn * ue)
        along = ve_ms * ue + vn_ms * un
        speed = math.hypot(ve_ms, vn_ms)
        if not (-self.length_m <= s <= 0.0) or cross > self.on_line_m or speed < 1.0:
            return None
        if along < speed * math.cos(math.radians(self.course_tol_deg)):
            return None
        return s, along
