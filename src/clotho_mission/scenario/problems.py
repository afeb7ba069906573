"""Collect the problems of one input file, in file order, and raise them together.

Shared by every YAML file the tool reads (scenario, fleet): :meth:`Problems.validate` checks data
against a pydantic model and words each error with :func:`~.messages.describe`; :meth:`at` adds a
problem found by hand. Keys carry the line they stand on (``(line N)``) when the file was read
with :func:`~.yaml_lines.parse_yaml`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from clotho_mission.errors import InputError, Problem
from clotho_mission.scenario.messages import DICT_KEY, Loc, describe, key_path

M = TypeVar("M", bound=BaseModel)

#: where problems in other files (GeoJSON) sort: after every line of this file
_OTHER_FILES = 2e9
_NO_LINE = 1e9


@dataclass
class Problems:
    """The problems found so far in the file ``name``; ``lines`` maps key paths to lines."""

    name: str
    lines: dict[Loc, int] = field(default_factory=dict)
    found: list[Problem] = field(default_factory=list)
    _rank: list[float] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.found)

    def add(self, problem: Problem, line: int | None = None) -> None:
        """Record a problem; they are reported in file order (line), other files after."""
        self.found.append(problem)
        if problem.file != self.name:
            self._rank.append(_OTHER_FILES)
        else:
            self._rank.append(float(line) if line is not None else _NO_LINE)

    def at(self, loc: Loc, message: str, *, file: str | None = None) -> None:
        """A problem at the key ``loc`` of this file (or of ``file``, without a line)."""
        line = self.line(loc) if file is None else None
        suffix = f" (line {line})" if line is not None else ""
        self.add(Problem(file or self.name, key_path(loc), message + suffix), line)

    def line(self, loc: Loc) -> int | None:
        """The line of ``loc``, or of its nearest parent that the file has (None for the top)."""
        for cut in range(len(loc), 0, -1):
            line = self.lines.get(loc[:cut])
            if line is not None:
                return line
        return None

    def validate(self, model: type[M], data: Any, loc: Loc = ()) -> M | None:
        """``model`` validated from ``data`` (found at ``loc``), or None after recording why."""
        try:
            return model.model_validate(data)
        except ValidationError as exc:
            for err in exc.errors(include_url=False):
                if err["type"] == "invalid_key" or (self.lines and _dict_key_not_a_name(err)):
                    continue  # a key that is not a name: reported with its line by parse_yaml
                sub, message = describe(model, err)
                self.at(loc + sub, message)
            return None

    def error(self, cls: type[InputError]) -> InputError:
        """All problems as one error of ``cls``, in file order."""
        order = sorted(range(len(self.found)), key=lambda i: (self._rank[i], i))
        return cls([self.found[i] for i in order])


def _dict_key_not_a_name(err: Any) -> bool:
    """A mapping's key (``[key]`` in the location) that YAML gave as no string (``2:``)."""
    loc = tuple(err["loc"])
    return DICT_KEY in loc and not isinstance(loc[loc.index(DICT_KEY) - 1], str)
