"""Time deconfliction of a fleet along fixed paths (paper section 4) and its dense verification.

Public API: :class:`TimingVehicle`, :func:`deconflict` -> :class:`FleetTiming`, :class:`Trajectory`,
:func:`verify_fleet` -> :class:`VerificationReport` (with :class:`VerifyVehicle`).
"""

from clotho_mission.timing.deconflict import (
    Attempt,
    ConflictDecision,
    FleetTiming,
    TimingVehicle,
    VehicleTiming,
    deconflict,
)
from clotho_mission.timing.optimize import TimingConfig
from clotho_mission.timing.reference import ReferencePlan, reference_plan
from clotho_mission.timing.trajectory import Trajectory, constant_speed
from clotho_mission.timing.verify import (
    PairSeparation,
    VerificationReport,
    VerifyVehicle,
    Violation,
    separation,
    verify_fleet,
)

__all__ = [
    "Attempt",
    "ConflictDecision",
    "FleetTiming",
    "PairSeparation",
    "ReferencePlan",
    "TimingConfig",
    "TimingVehicle",
    "Trajectory",
    "VehicleTiming",
    "VerificationReport",
    "VerifyVehicle",
    "Violation",
    "constant_speed",
    "deconflict",
    "reference_plan",
    "separation",
    "verify_fleet",
]
