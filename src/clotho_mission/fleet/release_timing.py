"""Moved to :mod:`clotho_mission.flight.release_model` (the model is core: the whole-flight safety
check uses it too); kept as an alias while code that imports the old name is updated."""

from clotho_mission.flight.release_model import *  # noqa: F401,F403
from clotho_mission.flight.release_model import _track_nu  # noqa: F401
