"""What the single-aircraft planner returns: routes and the planned path with its figures."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from clotho_mission.geometry.path import Path

#: route kinds, as indices and names
ROUTE_START, ROUTE_GOAL, ROUTE_GRID, ROUTE_VERTEX, ROUTE_DEPART, ROUTE_ARRIVE = range(6)
ROUTE_TANGENT = 6
ROUTE_KINDS = ("start", "goal", "grid", "vertex", "depart", "arrive", "tangent")


@dataclass(frozen=True)
class Route:
    """An admissible route (Definition 2): the oriented line through (east, north) with
    ``heading_rad``; ``kind`` is start | goal | grid | vertex | depart | arrive | tangent."""

    east_m: float
    north_m: float
    heading_rad: float
    kind: str


@dataclass(frozen=True)
class PlannedPath:
    """The shortest flyable path found, and what it took to find it.

    ``graph_length_m`` is the Dijkstra distance (sum of the edge weights on the path); it equals
    ``path.length_m`` to rounding unless the refinement (planning.refine) shortened the path.
    """

    path: Path
    routes_used: tuple[Route, ...]
    graph_nodes: int
    graph_edges: int
    stage_times_s: dict[str, float] = field(default_factory=dict)
    graph_length_m: float = 0.0
    routes: int = 0
    #: ordered turns at the crossings of the routes searched (2 nodes each), before a bound pruned
    #: them (a search under a bound leaves out the routes that miss its ellipse, see plan_path;
    #: ``routes`` counts them all); graph_nodes counts the graph actually searched
    full_turns: int = 0
    #: how much the refinement after the search shortened the graph's path (m, >= 0); then
    #: path.length_m = graph_length_m - refinement_gain_m
    refinement_gain_m: float = 0.0


class Stopwatch:
    """Wall time per planning stage (s)."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + now - self._t
        self._t = now
