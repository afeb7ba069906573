"""Single-aircraft flyable path planning on a graph of admissible routes (paper section 3).

``plan_path(start, goal, zones, limits, config) -> PlannedPath`` is the stage's API; see
:mod:`clotho_mission.planning.planner` for the algorithm, :mod:`.grid` for how the paper's m maps
to a grid, and :mod:`.clearance` for how zones are kept out.
"""

from clotho_mission.planning.clearance import grown_zones
from clotho_mission.planning.config import PlannerConfig
from clotho_mission.planning.planner import PlannedPath, Route, plan_path

__all__ = ["PlannedPath", "PlannerConfig", "Route", "grown_zones", "plan_path"]
