"""The values a generated mission is made of: the mission, its figures, where its end loiter goes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.mission.items import Home, MissionItem


class GeoFrame(Protocol):
    """What the mission needs of geo.frame.EnuFrame."""

    def to_geodetic(self, east_m: Any, north_m: Any, up_m: Any = 0.0) -> tuple[Any, Any, Any]: ...

    def to_enu(self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


@dataclass(frozen=True)
class MissionStats:
    """Figures of one generated mission (lengths m, speeds m/s)."""

    item_count: int
    waypoint_count: int  # route waypoints A..B
    speed_change_count: int  # DO_CHANGE_SPEED items, the initial one included
    deviation_tolerance_m: float  # tolerance used (mission.max_deviation, grown to fit the budget)
    max_leg_deviation_m: float  # largest distance of the planned curve from its legs
    min_zone_clearance_m: float  # legs vs grown zones (inf without zones; < 0 = a cut)
    planned_min_zone_clearance_m: float  # the planned curve vs grown zones
    hold_clearance_m: float  # hold loiter circle and its leg into A vs grown zones (inf: none)
    #: end loiter circle / landing legs / the straight goal-to-home line of RTL vs grown zones; a
    #: hold, end loiter or landing that enters a zone is refused, RTL (flown by the autopilot's
    #: own logic) is only reported
    end_clearance_m: float
    min_speed_ms: float
    max_speed_ms: float
    start_seq: int  # seq of the route's first waypoint A (the release target of a hold)
    hold_seq: int | None  # seq of the hold loiter
    end_seq: int  # seq of the route's last waypoint B


@dataclass(frozen=True)
class EndLoiter:
    """Where the end loiter goes (ENU m, altitude above home): its centre, signed radius (ArduPilot:
    + = clockwise), altitude, and an optional run-out waypoint flown from B first (see
    :mod:`clotho_mission.safety.placement`)."""

    centre_en_m: tuple[float, float]
    signed_radius_m: float
    altitude_m: float
    runout_en_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class SpeedSchedule:
    """The route's speed stretches as its mission issues them, in plan time: stretch k's command
    is issued at ``issue_t_s[k]`` (the first at A, t = 0; ArduPlane's the airframe's response lead
    before the stretch starts, :mod:`clotho_mission.mission.speed_lead`) and asks for the
    stretch's mean planned speed along the path ``ground_ms[k]``. A time keeper's feed-forward
    follows this, not the trajectory's own speed: then a led item and the keeper's re-sent command
    agree instead of the keeper undoing the lead."""

    issue_t_s: tuple[float, ...]
    ground_ms: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.issue_t_s or len(self.issue_t_s) != len(self.ground_ms):
            raise ValueError("SpeedSchedule: one speed per issue time, at least one")
        if any(b < a for a, b in zip(self.issue_t_s, self.issue_t_s[1:])):
            raise ValueError("SpeedSchedule: issue times must not decrease")

    def speed_at(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """The speed in force at plan time ``t_s`` (before the first issue: the first one's)."""
        k = np.searchsorted(np.asarray(self.issue_t_s), np.asarray(t_s, dtype=float), "right")
        return np.asarray(self.ground_ms, dtype=float)[np.maximum(k - 1, 0)]


@dataclass(frozen=True)
class Mission:
    """A vehicle's mission: items numbered for its autopilot, its home, figures."""

    vehicle_id: str
    autopilot: str
    items: tuple[MissionItem, ...]
    home: Home
    stats: MissionStats
    #: route waypoint positions (ENU m) and arc lengths on the planned path, for checks and plots
    route_s_m: tuple[float, ...] = ()
    #: the route's speed stretches as issued (None: a mission without a timed route)
    speed_schedule: SpeedSchedule | None = None
