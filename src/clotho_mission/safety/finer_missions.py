"""Missions built finer where only the as-commanded flight loses separation (pure).

The whole-flight check flies each mission twice (:mod:`clotho_mission.safety.fleet`): as planned,
and as its items command it, whose route stays within the mission's tolerances of the plan (legs
within ``mission.max_deviation`` of the curve, speeds within ``speed_step`` and an along-track lag
within ``max_deviation``: :mod:`clotho_mission.mission.speeds`). The deconfliction keeps pairs at
R_safe as planned, so a pair it left just over R_safe can come that lag closer as commanded: at
N = 1000 two pairs planned 20.03 and 21.05 m apart came 19.81 and 19.69 m apart as commanded
(3.7 m of along-track lag, 0.1 s of arrival), and the plan was refused.

Where a loss is the commanded model's alone (the plan keeps that pair), both vehicles' missions
are built again with the tolerances halved (:data:`MAX_LEVEL` times at most), and the fleet is
checked again. A loss the plan itself has is not the missions' to mend and is left as it is; so is
one that finer missions do not remove (the verification then refuses the plan, naming it). A
vehicle whose mission cannot be built finer (the item budget, the autopilot's sequencing) keeps
the one it has. Vehicles without such a loss keep their missions bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

from clotho_mission.errors import MissionError
from clotho_mission.mission.values import Mission
from clotho_mission.safety.fleet import WholeFlightReport
from clotho_mission.scenario.model import MissionSettings

#: how many times a vehicle's tolerances are halved at most (3 m -> 0.375 m, 0.5 -> 0.0625 m/s)
MAX_LEVEL = 3


def finer_settings(settings: MissionSettings, level: int) -> MissionSettings:
    """``settings`` with the deviation tolerance and the speed step halved ``level`` times."""
    if not level:
        return settings
    return replace(
        settings,
        max_deviation_m=settings.max_deviation_m / 2**level,
        speed_step_ms=settings.speed_step_ms / 2**level,
    )


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine_commanded_losses` did: the missions, their check, a note per step."""

    missions: dict[str, Mission]
    whole_flight: tuple[WholeFlightReport, ...]
    #: vehicle id -> how many times its tolerances were halved (absent: not rebuilt)
    levels: dict[str, int]
    notes: tuple[str, ...]


def commanded_only_losses(reports: tuple[WholeFlightReport, ...]) -> list[tuple[str, str, float]]:
    """(a, b, min_m) of every commanded-model loss whose pair the planned model keeps apart."""
    planned = {
        frozenset((hit.a, hit.b)) for w in reports if w.model == "planned" for hit in w.losses
    }
    return [
        (hit.a, hit.b, hit.min_m)
        for w in reports
        if w.model == "commanded"
        for hit in w.losses
        if frozenset((hit.a, hit.b)) not in planned
    ]


def refine_commanded_losses(
    missions: Mapping[str, Mission],
    whole_flight: tuple[WholeFlightReport, ...],
    build: Callable[[str, int], Mission],
    check: Callable[[Mapping[str, Mission]], tuple[WholeFlightReport, ...]],
    max_level: int = MAX_LEVEL,
) -> Refinement:
    """Rebuild the missions of vehicles in commanded-only losses with finer tolerances (module
    docstring) until none is left or none can be rebuilt finer.

    ``build(vid, level)`` builds ``vid``'s mission with its tolerances divided by 2**level;
    ``check(missions)`` is the whole-flight check of the fleet with these missions (both models).
    """
    current = dict(missions)
    reports = whole_flight
    levels: dict[str, int] = {}
    stuck: set[str] = set()
    notes: list[str] = []
    while True:
        found = commanded_only_losses(reports)
        if not found:
            return Refinement(current, reports, levels, tuple(notes))
        rebuilt: list[str] = []
        for vid in sorted({v for a, b, _ in found for v in (a, b)} - stuck):
            level = levels.get(vid, 0) + 1
            if level > max_level:
                stuck.add(vid)
                continue
            try:
                finer = build(vid, level)
            except MissionError as exc:
                stuck.add(vid)
                notes.append(f"{vid}: no finer mission ({exc})")
                continue
            old = current[vid].stats.deviation_tolerance_m
            if not finer.stats.deviation_tolerance_m < old:  # the item budget grew it back
                stuck.add(vid)
                notes.append(
                    f"{vid}: no finer mission within mission.max_items (tolerance stays "
                    f"{old:.2f} m)"
                )
                continue
            current[vid], levels[vid] = finer, level
            rebuilt.append(vid)
        if not rebuilt:
            return Refinement(current, reports, levels, tuple(notes))
        pairs = ", ".join(f"{a}/{b} {m:.2f} m" for a, b, m in found)
        tolerances = ", ".join(
            f"{v} {current[v].stats.deviation_tolerance_m:.2f} m" for v in rebuilt
        )
        notes.append(
            f"as commanded {pairs} (the plan keeps them apart): missions built finer, "
            f"deviation tolerance {tolerances}"
        )
        reports = check(current)
