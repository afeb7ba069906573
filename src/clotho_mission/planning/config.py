"""Planner parameters (the paper's m and n, plus the choices the paper leaves open)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of the route graph (paper section 3, Algorithm 1).

    ``grid_points`` is the paper's m: the grid W has exactly m points (see
    :func:`clotho_mission.planning.grid.grid_points` for the layout). ``directions`` is the paper's
    n: prescribed directions k*180/n deg (k = 0..n-1), each in both orientations. ``margin_m`` grows
    every zone (mitred, so the grown zone contains every point within ``margin_m`` of the zone) and
    the grid's bounding box. ``corner_routes`` adds routes beyond the paper (through the grown zone
    vertices, and the earliest departure from A / latest arrival at B in every direction).
    ``tangent_routes`` adds the common tangents of the start, goal and zone-corner turning circles
    (:mod:`clotho_mission.planning.tangents`); off, the route set is the paper's (plus corner
    routes if on). ``refine`` shortens the graph's best path locally afterwards
    (:mod:`clotho_mission.planning.refine`).

    ``max_turn_deg`` caps the heading change of one turn: near 180 deg the turn's entry and exit lie
    R tan(dpsi/2) from the crossing (about 970 m at R = 260 m and 150 deg); sharper reversals are
    flown as two turns. ``direction_tol_deg`` merges near-parallel admissible directions (zone
    edges, prescribed ones) so almost-parallel routes do not spawn far-away crossings.
    """

    grid_points: int = 16
    directions: int = 6
    margin_m: float = 0.0
    corner_routes: bool = True
    tangent_routes: bool = True
    refine: bool = True
    max_turn_deg: float = 150.0
    direction_tol_deg: float = 0.5

    def __post_init__(self) -> None:
        if self.grid_points < 0:
            raise ValueError(f"grid_points must be >= 0, got {self.grid_points}")
        if self.directions < 1:
            raise ValueError(f"directions must be >= 1, got {self.directions}")
        if not (self.margin_m >= 0 and math.isfinite(self.margin_m)):
            raise ValueError(f"margin_m must be >= 0, got {self.margin_m}")
        if not (0 < self.max_turn_deg < 180):
            raise ValueError(f"max_turn_deg must be in (0, 180), got {self.max_turn_deg}")
        if not (0 <= self.direction_tol_deg < 45):
            raise ValueError(f"direction_tol_deg must be in [0, 45), got {self.direction_tol_deg}")

    @staticmethod
    def from_settings(settings: Any) -> PlannerConfig:
        """From a :class:`clotho_mission.scenario.model.PlannerSettings` (or anything shaped so)."""
        return PlannerConfig(
            grid_points=int(settings.grid_points),
            directions=int(settings.directions),
            margin_m=float(settings.margin_m),
            corner_routes=bool(settings.corner_routes),
            tangent_routes=bool(getattr(settings, "tangent_routes", True)),
            refine=bool(getattr(settings, "refine", True)),
        )
