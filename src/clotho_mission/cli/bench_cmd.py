"""``clotho-mission bench``: run the standard benchmark suites, print tables or JSON."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from clotho_mission.bench import (
    SUITE_MODULES,
    BenchOptions,
    BenchTable,
    load_suites,
    run_suites,
)
from clotho_mission.formats.atomic import write_text_atomic

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table


def register(subparsers: Any) -> None:
    # The suites are imported only when the command runs, so every other command starts fast;
    # a suite's name is the name of its module (bench.SUITE_MODULES).
    names = list(SUITE_MODULES)
    parser = subparsers.add_parser(
        "bench",
        help="run the benchmark suites (planning, plan_wall, deconfliction, upload, peers, scale, "
        "robustness)",
        description="Run benchmark suites and print their tables. Suites: planning (the paper's "
        "sensitivity grid T1..T12 on test cases 1 and 2: length, ratio to the lower bound, graph "
        "size, time per stage), deconfliction, upload, peers (seeded zone-field fleets and the "
        "paper's cases 1 and 2 against OMPL DubinsStateSpace + BIT*: lengths, ratio, Dubins "
        "distance, times; needs `pip install ompl`), scale (the whole plan pipeline on seeded "
        "corridor fleets of 100, 300 and 1000 aircraft: time per stage, memory, separation, "
        "delay, growth with N), robustness (Monte-Carlo runs/s, local pool "
        "and Dask, 1 and 2 cores); `all` runs every one.",
    )
    parser.add_argument(
        "--suite",
        action="append",
        choices=[*names, "all"],
        help="suite to run (repeatable; default: planning)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("-o", "--output", help="also write the JSON results to this file")
    parser.add_argument(
        "--repeat", type=int, default=3, help="repeats per timed run; the best is kept (default 3)"
    )
    parser.add_argument("--quick", action="store_true", help="a reduced run (smoke test)")
    parser.add_argument(
        "--plots", metavar="DIR", help="write the suites' figures (PNG) into this directory"
    )
    parser.add_argument(
        "--seed", type=int, default=1, help="first seed of the seeded fleets and the peer's seed"
    )
    parser.add_argument(
        "--fleets", type=int, default=5, help="seeded fleets of the peers suite (default 5)"
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=20.0,
        metavar="S",
        help="the peer planner's time per aircraft in seconds (default 20)",
    )
    parser.add_argument(
        "--sizes",
        metavar="N,N,...",
        help="fleet sizes of the scale suite, comma-separated (default 100,300,1000)",
    )
    parser.set_defaults(func=run)


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:.4f}" if abs(value) < 10 else f"{value:.2f}"
    return str(value)


def _render(console: Console, table: BenchTable) -> None:
    out = Table(title=table.title, header_style="bold")
    for col in table.columns:
        out.add_column(
            table.labels.get(col, col), justify="left" if col in ("config", "case") else "right"
        )
    for row in table.rows:
        out.add_row(*(_cell(row.get(col)) for col in table.columns))
    console.print(out)
    for note in table.notes:
        console.print(f"  {note}", style="dim")


def run(args: argparse.Namespace) -> int:
    if args.repeat < 1:
        print("error: --repeat must be at least 1", file=sys.stderr)
        return 2
    if args.fleets < 1 or not args.budget > 0:
        print("error: --fleets must be at least 1 and --budget positive", file=sys.stderr)
        return 2
    try:
        sizes = tuple(int(x) for x in args.sizes.split(",")) if args.sizes else ()
    except ValueError:
        sizes = (0,)
    if any(not 1 <= n <= 2000 for n in sizes):
        print(
            f"error: --sizes: expected sizes in 1..2000 like 100,300, got {args.sizes!r}",
            file=sys.stderr,
        )
        return 2
    names = args.suite or ["planning"]
    err = Console(stderr=True)
    options = BenchOptions(
        repeat=args.repeat,
        quick=args.quick,
        progress=None if args.json else (lambda msg: err.print(msg, style="dim")),
        plots_dir=args.plots,
        seed=args.seed,
        fleets=args.fleets,
        budget_s=args.budget,
        sizes=sizes,
    )
    missing = [n for n in names if n != "all" and n not in load_suites()]
    if missing:
        print(f"error: bench suite {missing[0]!r} is not available", file=sys.stderr)
        return 2
    results = run_suites(names, options)
    document = {
        "format": "clotho-mission/bench",
        "version": 1,
        "suites": {name: [t.to_json() for t in tables] for name, tables in results.items()},
    }
    text = json.dumps(document, indent=2)
    if args.output:
        write_text_atomic(args.output, text + "\n")
    if args.json:
        print(text)
    else:
        console = Console()
        if not console.is_terminal:
            console = Console(width=200)  # piped: do not squeeze wide tables to 80 columns
        for tables in results.values():
            for table in tables:
                _render(console, table)
    return 0
