"""One error hierarchy for the whole tool.

Every error a user can cause or act on derives from :class:`ClothoError`. The command-line face
turns them into a message and an exit status (:attr:`ClothoError.exit_status`) without a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


class ClothoError(Exception):
    """Base of every error clotho-mission raises on purpose."""

    #: exit status the command line uses for this kind of error
    exit_status: int = 2


@dataclass(frozen=True)
class Problem:
    """One problem found in an input file: where it is and what was expected."""

    file: str
    key: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        return f"{where}: {self.message}"


class InputError(ClothoError):
    """A file given by the user is wrong. Carries one :class:`Problem` per mistake found."""

    exit_status = 2

    def __init__(self, problems: list[Problem] | tuple[Problem, ...]):
        self.problems = tuple(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    @classmethod
    def single(cls, file: str, key: str, message: str) -> InputError:
        return cls([Problem(file, key, message)])


class ScenarioError(InputError):
    """A scenario file is malformed or semantically impossible (start inside a zone, ...)."""


class FleetFileError(InputError):
    """A fleet file (fleet.yaml) is wrong."""


class FormatError(InputError):
    """A mission or plan file (.plan, .waypoints, fleet_plan.json, GeoJSON) cannot be read."""


class PlanningError(ClothoError):
    """No flyable path exists for a vehicle (goal unreachable with the given graph)."""

    exit_status = 2

    def __init__(self, vehicle: str, message: str):
        self.vehicle = vehicle
        self.detail = message
        super().__init__(f"{vehicle}: {message}")

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        # picklable with its two arguments (it crosses process boundaries in a planning pool)
        return (type(self), (self.vehicle, self.detail))


class DeconflictionError(ClothoError):
    """Speed changes (and every fallback tried) cannot keep the fleet apart."""

    exit_status = 1


class MissionError(ClothoError):
    """Mission items cannot be generated (item budget, speed outside the airspeed range, ...)."""

    exit_status = 2

    def __init__(self, vehicle: str, message: str):
        self.vehicle = vehicle
        super().__init__(f"{vehicle}: {message}")


class WindError(MissionError):
    """The scenario's wind leaves a vehicle no airspeed within its range for its planned path
    (a headwind faster than it can fly, or no ground speed reachable on every heading)."""

    exit_status = 2


class VerificationError(ClothoError):
    """An independent check of a plan found a violation."""

    exit_status = 1


class LinkError(ClothoError):
    """A MAVLink connection could not be opened or went silent."""

    exit_status = 1


class UploadError(ClothoError):
    """A mission transfer with one vehicle failed.

    ``result`` is the MAV_MISSION_RESULT name (or ``"TIMEOUT"``), ``operation`` what was being done
    ("upload", "download", "clear", "set_current").
    """

    exit_status = 1

    def __init__(self, vehicle: str, result: str, operation: str, message: str = ""):
        self.vehicle = vehicle
        self.result = result
        self.operation = operation
        text = f"{vehicle}: {operation} failed: {result}"
        if message:
            text += f" ({message})"
        super().__init__(text)
