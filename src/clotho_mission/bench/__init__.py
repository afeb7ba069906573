"""The standard benchmark suites behind ``clotho-mission bench``.

A suite is a function that runs one family of measurements and returns tables of results. Suites
register themselves by name when their module is imported; ``clotho-mission bench --suite NAME``
runs one, ``--suite all`` runs every registered suite in registration order.

Registration API (used by bench/planning.py, bench/deconfliction.py, bench/upload.py,
bench/robustness.py)::

    from clotho_mission.bench import BenchOptions, BenchTable, register

    @register("deconfliction", "time, delay and conflicts for the paper's fleets")
    def run(options: BenchOptions) -> list[BenchTable]:
        rows = [{"case": "paper_case3", "time_s": 0.42, ...}]
        options.report("case 3 done")          # optional progress line
        return [BenchTable("Deconfliction", columns=("case", "time_s"), rows=rows)]

- ``columns`` names the keys of each row shown on screen, in order; rows are JSON-able dicts
  (numbers, strings, booleans, None) and may carry more keys than are shown (all go to --json);
  ``labels`` may give shorter screen headers for some keys.
- ``options.repeat`` is how many times to repeat a timed run (report the best), ``options.quick``
  asks for a reduced run (CI smoke tests), ``options.plots_dir`` (when set) is where a suite may
  write PNG figures (atomically, through formats.atomic).
- Add the module's name to :data:`SUITE_MODULES` so ``load_suites`` imports it; a module that is
  missing (not written yet) is skipped.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: modules under clotho_mission.bench that define suites, imported by load_suites()
SUITE_MODULES = (
    "planning",
    "plan_wall",
    "deconfliction",
    "upload",
    "peers",
    "scale",
    "robustness",
)


@dataclass(frozen=True)
class BenchOptions:
    """What the caller asks of a suite run."""

    repeat: int = 3
    quick: bool = False
    progress: Callable[[str], None] | None = None
    #: where a suite may write figures (None: no figures)
    plots_dir: str | None = None
    #: seeded suites (peers): the first seed, how many seeded fleets, a peer planner's budget (s)
    seed: int = 1
    fleets: int = 5
    budget_s: float = 20.0
    #: fleet sizes for the scale suite (empty: its defaults)
    sizes: tuple[int, ...] = ()

    def report(self, message: str) -> None:
        if self.progress is not None:
            self.progress(message)


@dataclass(frozen=True)
class BenchTable:
    """One table of results: a title, the columns shown on screen, JSON-able rows, notes."""

    title: str
    columns: tuple[str, ...]
    rows: list[dict[str, Any]]
    notes: list[str] = field(default_factory=list)
    #: optional short screen headers by column key (the key is shown otherwise)
    labels: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "title": self.title,
            "columns": list(self.columns),
            "rows": self.rows,
            "notes": self.notes,
        }


SuiteFunction = Callable[[BenchOptions], list[BenchTable]]


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    run: SuiteFunction


#: registered suites by name, in registration order
SUITES: dict[str, Suite] = {}


def register(name: str, description: str) -> Callable[[SuiteFunction], SuiteFunction]:
    """Decorator: register ``function`` as the suite ``name`` (names are unique)."""

    def decorate(function: SuiteFunction) -> SuiteFunction:
        if name in SUITES and SUITES[name].run is not function:
            raise ValueError(f"bench suite {name!r} is registered twice")
        SUITES[name] = Suite(name, description, function)
        return function

    return decorate


def load_suites() -> dict[str, Suite]:
    """Import every module of :data:`SUITE_MODULES` that exists; returns the registry."""
    for module in SUITE_MODULES:
        full = f"clotho_mission.bench.{module}"
        try:
            importlib.import_module(full)
        except ModuleNotFoundError as exc:
            if exc.name != full:
                raise
    return SUITES


def run_suites(names: list[str], options: BenchOptions) -> dict[str, list[BenchTable]]:
    """Run the named suites (``["all"]`` for every one) and return their tables by suite."""
    suites = load_suites()
    chosen = list(suites) if names == ["all"] or "all" in names else names
    out: dict[str, list[BenchTable]] = {}
    for name in chosen:
        if name not in suites:
            raise KeyError(name)
        out[name] = suites[name].run(options)
    return out
