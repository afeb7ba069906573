"""Mission generation (pure): timed trajectories become MAVLink mission items.

``build_mission`` (densification, speed changes, the autopilot's skeleton) and
``as_commanded_trajectory`` (what the items command, as timed positions).
"""

from clotho_mission.mission.as_flown import AsCommanded, as_commanded_trajectory
from clotho_mission.mission.build import build_mission
from clotho_mission.mission.items import Home, MissionItem
from clotho_mission.mission.values import Mission, MissionStats

__all__ = [
    "AsCommanded",
    "Home",
    "Mission",
    "MissionItem",
    "MissionStats",
    "as_commanded_trajectory",
    "build_mission",
]
