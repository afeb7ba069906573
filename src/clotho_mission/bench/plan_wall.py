"""The whole ``clotho-mission plan`` command as a user runs it: wall time by stage.

Each case runs as a fresh process (``python -m clotho_mission plan SCENARIO -o OUT --json``), so
the figure includes what a user waits for beyond the pipeline: the interpreter and its imports,
loading the scenario, writing the fleet plan and the per-vehicle files. The stages come from the
command's own ``stage_times_s``; ``other_s`` is the wall time they do not cover (start-up, imports,
files). Best of ``repeat`` runs (the least disturbed by the rest of the machine). The command
starts its planning processes before it imports the rest of the pipeline, so "planning" covers
those imports too.

Cases: the seeded zone-field fleets of the peer suite (8 aircraft among 4 zones; ``--seed`` /
``--fleets``) and the paper's 10-aircraft corridor (missions/paper_case4_10uav.yaml). Goal
(issue 10): the whole ``plan`` of an 8-aircraft fleet in <= 3 s on a 2-core machine, judged on
the default command (with its plots, ``with_plots_s``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path as FsPath
from typing import Any

import yaml

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.synthetic.zone_field import zone_field_document

MISSIONS = FsPath(__file__).resolve().parents[3] / "missions"
#: the goal for an 8-aircraft fleet, whole command, wall (s)
GOAL_WALL_S = 3.0
STAGES = ("planning", "deconfliction", "missions", "verification")


def _plan_once(scenario: FsPath, out: FsPath, plots: bool) -> tuple[float, dict[str, Any]]:
    command = [sys.executable, "-m", "clotho_mission", "plan", str(scenario), "-o", str(out)]
    command += ["--json"] if plots else ["--json", "--no-plots"]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall_s = time.perf_counter() - started
    if done.returncode not in (0, 1):  # 1: a verification finding, still a timed run
        raise RuntimeError(f"plan {scenario.name} failed ({done.returncode}): {done.stderr[-400:]}")
    return wall_s, json.loads(done.stdout)


def _row(name: str, scenario: FsPath, work: FsPath, options: BenchOptions) -> dict[str, Any]:
    best: tuple[float, dict[str, Any]] | None = None
    for k in range(max(1, options.repeat)):
        run = _plan_once(scenario, work / f"{name}-{k}", plots=False)
        if best is None or run[0] < best[0]:
            best = run
    assert best is not None
    wall_s, summary = best
    stages = summary.get("stage_times_s", {})
    row: dict[str, Any] = {"case": name, "aircraft": len(summary["vehicles"]), "wall_s": wall_s}
    for stage in STAGES:
        row[f"{stage}_s"] = float(stages.get(stage, 0.0))
    row["other_s"] = wall_s - sum(row[f"{s}_s"] for s in STAGES)
    row["with_plots_s"] = min(
        _plan_once(scenario, work / f"{name}-plots-{k}", plots=True)[0]
        for k in range(max(1, options.repeat))
    )
    row["ok"] = bool(summary["ok"])
    # the goal is stated for 8-aircraft fleets only; other sizes have none (None, not "met"). It
    # is judged on the command as a user runs it: the default, with the plots
    row["goal_met"] = row["with_plots_s"] <= GOAL_WALL_S if row["aircraft"] == 8 else None
    return {k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}


@register("plan_wall", "the whole `plan` command, wall time by stage (zone-field fleets, case 4)")
def run(options: BenchOptions) -> list[BenchTable]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="clotho-plan-wall-") as tmp:
        work = FsPath(tmp)
        cases: list[tuple[str, FsPath]] = []
        for seed in range(options.seed, options.seed + (1 if options.quick else options.fleets)):
            scenario = work / f"zone_field_{seed}.yaml"
            scenario.write_text(yaml.safe_dump(zone_field_document(seed), sort_keys=False))
            cases.append((f"zone field {seed}", scenario))
        if not options.quick:
            cases.append(("paper case 4 (10)", MISSIONS / "paper_case4_10uav.yaml"))
        for name, scenario in cases:
            rows.append(_row(name, scenario, work, options))
            options.report(f"{name}: {rows[-1]['wall_s']} s")
    columns = ("case", "aircraft", "wall_s", *(f"{s}_s" for s in STAGES), "other_s")
    return [
        BenchTable(
            "plan command, wall time by stage (best of repeat, --no-plots)",
            columns=(*columns, "with_plots_s", "goal_met"),
            rows=rows,
            notes=[
                f"goal: an 8-aircraft plan <= {GOAL_WALL_S:g} s wall, the default command with "
                "its plots (issue 10: goal_met); planning runs "
                "from the start of the planning processes (the rest of the imports happen "
                "meanwhile); other = start-up, imports before that, scenario and files; "
                "with_plots = the same with the PNG plots (best of repeat)",
                *_bytecode_note(),
            ],
            labels={f"{s}_s": s[:7] for s in STAGES},
        )
    ]


def _bytecode_note() -> list[str]:
    """A note when the runs cannot cache the package's bytecode: every run then compiles the
    package's modules (0.25-0.35 s here), which an installed copy does not."""
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        return [
            "PYTHONDONTWRITEBYTECODE is set: an editable checkout compiles its modules at every "
            "run (an installed copy has them compiled); unset it to time the command as installed"
        ]
    return []
