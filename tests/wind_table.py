"""Paper case 3 planned in a known wind and flown open-loop (no time-keeping) in the simulated
vehicle in that wind: the figures of the wind-planning report (issue 9, item 1).

    nice -n 19 env PYTHONPATH=src python tests/wind_table.py [SPEED FROM_DEG ...]

Per wind: the planned arrival, the plan's minimum separation (route, dense check), the
whole-flight minimum as planned and as commanded, the commanded airspeed range (ArduPlane EAS,
DO_CHANGE_SPEED), and in the sim: the worst A->B time error against the plan and the closest pair;
last, the still-air plan (what planning did before it knew the wind) flown in the same wind.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from clotho_mission.mission.airspeed import eas_to_tas
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import Wind, WindBand
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.fleet_flight import FlightSpec, fly
from clotho_mission.sim.wind import Wind as SimWind

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
#: ArduPlane SITL's plane.parm tuning (as tests/test_control_closed_loop.py); range 5-25 m/s
SITL_LIKE = dict(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)


def with_wind(scenario, speed_ms: float, from_deg: float):
    """The scenario with one steady wind (none for 0 m/s)."""
    return replace(scenario, wind=Wind((WindBand(speed_ms, from_deg),) if speed_ms > 0 else ()))


def specs_of(plan):
    """The sim's flight specs, the true airspeed at A from the first DO_CHANGE_SPEED (EAS)."""
    home = plan.origin.alt_m
    out = []
    for v in plan.vehicles:
        eas = next(i.param2 for i in v.mission.items if i.command == CMD_DO_CHANGE_SPEED)
        tas = float(eas_to_tas(eas, home + v.altitude_m))
        out.append(FlightSpec.of(v, tas_at_a_ms=tas))
    return out


def fly_plan(plan, speed_ms: float, from_deg: float):
    specs = specs_of(plan)
    airframe = Airframe(
        airspeed_min_ms=specs[0].tas_min_ms, airspeed_max_ms=specs[0].tas_max_ms, **SITL_LIKE
    )
    home = plan.origin.alt_m
    wind = SimWind.constant(speed_ms, from_deg) if speed_ms > 0 else SimWind()
    return fly(specs, plan.frame, airframe, wind, None,
               eas_to_tas=lambda eas, up: eas_to_tas(eas, home + up))  # fmt: skip


def commanded_eas(plan) -> tuple[float, float]:
    speeds = [i.param2 for v in plan.vehicles for i in v.mission.items
              if i.command == CMD_DO_CHANGE_SPEED]  # fmt: skip
    return min(speeds), max(speeds)


_STILL: list = []


def row(speed_ms: float, from_deg: float) -> str:
    base = load_scenario(MISSIONS / "paper_case3.yaml")
    if not _STILL:
        _STILL.append(run_pipeline(base).plan)
    blind = fly_plan(_STILL[0], speed_ms, from_deg)  # the wind-blind plan flown in this wind
    run = run_pipeline(with_wind(base, speed_ms, from_deg))
    plan = run.plan
    flown = fly_plan(plan, speed_ms, from_deg)
    lo, hi = commanded_eas(plan)
    whole = {w.model: w.min_m for w in run.whole_flight}
    arrival = max(v.trajectory.arrival_s for v in plan.vehicles)
    err = float(np.max(np.abs(flown.arrival_error_s)))
    a, b, d = flown.closest_pair
    return (
        f"| {speed_ms:g} m/s from {from_deg:g} | {arrival:.1f} s | {run.verification.min_separation_m:.1f} m "
        f"| {whole['planned']:.1f} / {whole['commanded']:.1f} m | {lo:.2f}..{hi:.2f} m/s "
        f"| {err:.2f} s | {d:.1f} m ({a}-{b}) | {'ok' if run.ok else 'FAILS verification'} "
        f"| {float(np.max(np.abs(blind.arrival_error_s))):.1f} s, {blind.closest_pair[2]:.1f} m |"
    )


if __name__ == "__main__":
    args = [float(x) for x in sys.argv[1:]]
    winds = list(zip(args[::2], args[1::2])) or [(0.0, 0.0)] + [
        (s, d) for s in (6.0, 10.0) for d in (0.0, 90.0, 180.0, 270.0)
    ]
    print("| wind | planned arrival | min separation (route) | whole flight planned / commanded "
          "| commanded EAS | sim: worst A->B error | sim: closest pair | plan "
          "| wind-blind plan in this wind: worst A->B error, closest pair |")
    print("|---|---|---|---|---|---|---|---|---|")
    for w in winds:
        try:
            print(row(*w), flush=True)
        except Exception as e:  # noqa: BLE001 - a table row says why a wind cannot be planned
            print(f"| {w[0]:g} m/s from {w[1]:g} | {type(e).__name__}: {e} |", flush=True)
