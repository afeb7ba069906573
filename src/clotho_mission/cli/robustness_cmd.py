"""``clotho-mission robustness PLAN --runs N``: Monte-Carlo flights of a fleet plan.

Flies the plan N times in the simulated fixed-wing vehicle, drawing start-time errors, wind
(mean speed and direction, gusts), an airspeed tracking bias and navigation error from the
seeded model of :mod:`clotho_mission.robustness.model`, with and without time-keeping, and
reports P(any pair < R_safe) with its Clopper-Pearson 95 % interval, the closest approach of
every pair and the arrival error of every vehicle, and the worst runs with their seeds.
Run k of a study with ``--seed S`` is seed S + k; ``--replay SEED`` flies that one run again,
bit for bit, and shows (and with -o plots) it.
Exit status 0 when no run lost separation, 1 when one did, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clotho_mission.errors import ClothoError

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table

MODES = {"keep-time": True, "no-keep-time": False}


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "robustness",
        help="Monte-Carlo flights of a fleet plan: P(loss of separation), arrival errors",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("plan", metavar="PLAN", help="fleet_plan.json (or the directory holding it)")
    p.add_argument("--runs", type=int, default=1000, help="runs per mode (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run (default 0)")
    p.add_argument(
        "--keep-time", action=argparse.BooleanOptionalAction, default=None,
        help="only with (--keep-time) or only without (--no-keep-time) time-keeping; "
        "default: both",
    )  # fmt: skip
    p.add_argument(
        "--shared-clock", action="store_true",
        help="time-keeping on the fleet's shared schedule clock (every vehicle slows or hastens "
        "with the one that cannot keep up) instead of each vehicle's own schedule",
    )  # fmt: skip
    m = p.add_argument_group("error model (standard deviations; see robustness.model)")
    m.add_argument("--start-sigma-s", type=float, default=1.0, help="start-time error (1 s)")
    m.add_argument("--wind-mean-ms", type=float, default=0.0, help="mean wind speed (0 m/s)")
    m.add_argument("--wind-sigma-ms", type=float, default=1.0, help="run-to-run wind speed (1)")
    m.add_argument(
        "--wind-from-deg", type=float, default=None,
        help="wind direction it blows from, compass deg (default: uniform per run)",
    )  # fmt: skip
    m.add_argument(
        "--wind-dir-sigma-deg", type=float, default=20.0,
        help="run-to-run spread of that direction (20 deg; 0: exactly --wind-from-deg)",
    )  # fmt: skip
    m.add_argument("--gust-sigma-ms", type=float, default=1.0, help="gusts per axis (1 m/s)")
    m.add_argument("--tas-sigma-ms", type=float, default=0.3, help="airspeed bias (0.3 m/s)")
    m.add_argument("--pos-sigma-m", type=float, default=1.5, help="navigation error (1.5 m)")
    e = p.add_argument_group("engine")
    e.add_argument("--engine", choices=("local", "dask"), default="local",
                   help="local processes (default) or a Dask cluster")  # fmt: skip
    e.add_argument("--address", help="the Dask scheduler, tcp://host:8786 (default: a local "
                   "cluster)")  # fmt: skip
    e.add_argument("--workers", type=int, default=None, help="processes (default: the cores)")
    e.add_argument("--chunk", type=int, default=None, help="runs per task (default: automatic)")
    p.add_argument("--replay", type=int, metavar="SEED", help="fly one run again and show it")
    p.add_argument("--worst", type=int, default=5, help="worst runs to list (default 5)")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON")
    p.add_argument("-o", "--output", metavar="DIR", help="write plots (PNG) and robustness.json")
    p.set_defaults(func=run)


def _error_model(args: argparse.Namespace) -> Any:
    from clotho_mission.robustness.model import ErrorModel

    try:
        return ErrorModel(
            start_sigma_s=args.start_sigma_s, wind_mean_ms=args.wind_mean_ms,
            wind_sigma_ms=args.wind_sigma_ms, wind_from_deg=args.wind_from_deg,
            wind_dir_sigma_deg=args.wind_dir_sigma_deg, gust_sigma_ms=args.gust_sigma_ms, tas_sigma_ms=args.tas_sigma_ms,
            pos_sigma_m=args.pos_sigma_m,
        )  # fmt: skip
    except ValueError as exc:
        raise _UsageError(str(exc)) from exc


class _UsageError(ClothoError):
    """A command-line value is out of range."""


def _flags(args: argparse.Namespace) -> str:
    """The error-model flags that differ from the defaults (for the replay hint)."""
    out = []
    for name, default in (("start_sigma_s", 1.0), ("wind_mean_ms", 0.0), ("wind_sigma_ms", 1.0),
                          ("wind_from_deg", None), ("wind_dir_sigma_deg", 20.0),
                          ("gust_sigma_ms", 1.0), ("tas_sigma_ms", 0.3),
                          ("pos_sigma_m", 1.5)):  # fmt: skip
        value = getattr(args, name)
        if value != default:
            out.append(f"--{name.replace('_', '-')} {value:g}")
    if getattr(args, "shared_clock", False):
        out.append("--shared-clock")
    return " ".join(out)


def run(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.worst < 0 or (args.workers is not None and args.workers < 1):
        raise _UsageError("--runs and --workers must be >= 1, --worst >= 0")
    target = Path(args.plan)
    if target.is_dir():
        target = target / "fleet_plan.json"
    from clotho_mission.engine import fleet_model, run_study
    from clotho_mission.formats.fleet_plan import read_fleet_plan
    from clotho_mission.robustness.stats import summarize
    from clotho_mission.sim.fleet_flight import KeepTime

    plan = read_fleet_plan(target)
    fm = fleet_model(plan, str(target))
    em = _error_model(args)
    modes = [k for k, v in MODES.items() if args.keep_time is None or v == args.keep_time]
    if args.replay is not None:
        return _replay(args, fm, em, modes)
    err = Console(stderr=True)
    doc: dict[str, Any] = {
        "format": "clotho-mission/robustness", "version": 1, "plan": str(target),
        "first_seed": args.seed, "error_model": em.to_dict(), "engine": args.engine,
        "shared_clock": args.shared_clock, "modes": {},
    }  # fmt: skip
    results = {}
    for mode in modes:
        keep = KeepTime(shared_clock=args.shared_clock) if MODES[mode] else None
        start = time.perf_counter()
        r = run_study(
            fm, em, keep, args.runs, first_seed=args.seed, engine=args.engine,
            workers=args.workers, address=args.address, chunk=args.chunk,
        )  # fmt: skip
        elapsed = time.perf_counter() - start
        if not args.json:
            err.print(f"{mode}: {args.runs} runs in {elapsed:.1f} s", style="dim")
        summary = summarize(fm, r, worst=args.worst)
        results[mode] = r
        doc["modes"][mode] = {**summary.to_dict(), "elapsed_s": elapsed,
                              "runs_per_s": args.runs / elapsed}  # fmt: skip
    if args.output:
        _write_outputs(args.output, doc, fm, results)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        _render(Console(), doc, args)
    lost = any(m["loss_of_separation"]["runs"] for m in doc["modes"].values())
    return 1 if lost else 0


def _write_outputs(out: str, doc: dict[str, Any], fm: Any, results: dict[str, Any]) -> None:
    from clotho_mission.formats.atomic import write_text_atomic
    from clotho_mission.report.robustness_plots import plot_study

    Path(out).mkdir(parents=True, exist_ok=True)
    write_text_atomic(Path(out) / "robustness.json", json.dumps(doc, indent=2) + "\n")
    plot_study(Path(out), fm, results)


def _fmt(x: Any, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _render(console: Console, doc: dict[str, Any], args: argparse.Namespace) -> None:
    for mode, m in doc["modes"].items():
        los = m["loss_of_separation"]
        lo, hi = los["interval"]
        console.print(
            f"[bold]{mode}[/bold]: P(any pair < {m['safety_distance_m']:g} m) = "
            f"{los['runs']}/{m['runs']} = {los['p']:.4f}, 95 % CI [{lo:.4f}, {hi:.4f}] "
            f"({los['method']}); {m['runs_per_s']:.1f} runs/s"
        )
        t = Table(title=f"closest approach per pair, {mode} (m)", header_style="bold")
        for col in ("pair", "< R_safe", "min", "p1", "p5", "p50", "worst seed"):
            t.add_column(col, justify="left" if col == "pair" else "right")
        for p in m["pairs"]:
            q = p["closest_approach_m"]
            t.add_row(p["pair"], str(p["loss_runs"]), _fmt(q["p0"]), _fmt(q["p1"]),
                      _fmt(q["p5"]), _fmt(q["p50"]), str(p["worst_seed"]))  # fmt: skip
        console.print(t)
        t = Table(title=f"arrival error per vehicle, {mode} (s)", header_style="bold")
        for col in ("vehicle", "p5", "p50", "p95", "max |e|", "not arrived", "commands"):
            t.add_column(col, justify="left" if col == "vehicle" else "right")
        for v in m["vehicles"]:
            q = v["arrival_error_s"]
            t.add_row(v["vehicle"], _fmt(q["p5"], 2), _fmt(q["p50"], 2), _fmt(q["p95"], 2),
                      _fmt(v["max_abs_s"], 2), str(v["not_arrived"]),
                      _fmt(v["commands_mean"], 0))  # fmt: skip
        console.print(t)
        t = Table(title=f"worst runs, {mode}", header_style="bold")
        for col in ("seed", "min m", "pair", "t s", "east m", "north m", "wind m/s", "from"):
            t.add_column(col, justify="right")
        for w in m["worst_runs"]:
            t.add_row(str(w["seed"]), _fmt(w["min_m"]), w["pair"], _fmt(w["t_s"]),
                      _fmt(w["east_m"], 0), _fmt(w["north_m"], 0), _fmt(w["wind_speed_ms"]),
                      _fmt(w["wind_from_deg"], 0))  # fmt: skip
        console.print(t)
        if m["worst_runs"]:
            flag = "--keep-time" if MODES[mode] else "--no-keep-time"
            extra = _flags(args)
            console.print(
                f"  replay one: clotho-mission robustness {args.plan} {flag} "
                f"--replay {m['worst_runs'][0]['seed']}" + (f" {extra}" if extra else ""),
                style="dim",
            )


def _replay(args: argparse.Namespace, fm: Any, em: Any, modes: list[str]) -> int:
    from clotho_mission.robustness.flight import simulate
    from clotho_mission.robustness.stats import worst_run
    from clotho_mission.sim.fleet_flight import KeepTime

    doc: dict[str, Any] = {"seed": args.replay, "error_model": em.to_dict(), "modes": {}}
    lost = False
    for mode in modes:
        keep = KeepTime(shared_clock=args.shared_clock) if MODES[mode] else None
        r = simulate(fm, em, [args.replay], keep, record=True)
        run_doc = worst_run(fm, r, 0)
        run_doc["pairs_m"] = dict(zip(fm.pair_names(), map(float, r.pair_min_m[0]), strict=True))
        doc["modes"][mode] = run_doc
        lost |= bool(r.min_m[0] < fm.safety_m)
        if args.output:
            from clotho_mission.report.robustness_plots import plot_replay

            Path(args.output).mkdir(parents=True, exist_ok=True)
            plot_replay(Path(args.output) / f"replay_{args.replay}_{mode}.png", fm, r, mode)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        console = Console()
        for mode, w in doc["modes"].items():
            console.print(
                f"[bold]seed {args.replay}, {mode}[/bold]: closest {w['min_m']:.2f} m "
                f"({w['pair']}, t = {w['t_s']:.1f} s, at east {w['east_m']:.0f} m, north "
                f"{w['north_m']:.0f} m); wind {w['wind_speed_ms']:.1f} m/s from "
                f"{w['wind_from_deg']:.0f} deg"
            )
            for v in fm.ids:
                a = w["arrival_error_s"][v]
                console.print(
                    f"  {v}: start error {w['start_error_s'][v]:+.2f} s, airspeed bias "
                    f"{w['tas_bias_ms'][v]:+.2f} m/s, arrival error "
                    + ("not arrived" if a is None else f"{a:+.2f} s")
                )
    return 1 if lost else 0
