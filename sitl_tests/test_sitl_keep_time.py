"""Time-keeping in wind, flown by ArduPlane SITL (issue 9 item 5): paper case 3 with SIM_WIND_SPD /
SIM_WIND_DIR set on every instance before arming, the wind also given in the scenario (`wind:`),
released and kept on time by the CLI, `clotho-mission start --fleet F --keep-time`, in a child
process, as a user runs it.

Measured by the fleet-flight harness (test_sitl_fleet_flight's helpers: positions at 10 Hz of sim
time on a second port): each vehicle's passage of A on the common clock (the predicted T0), its
passage of B against the schedule (T0 + the planned A->B time), cross-track error, and the closest
approach of every pair per pair of phases (hold, run-in, route, end loiter) over the whole flight.
Goals (issue 9): in 10 m/s of wind every pair >= R_safe, the A-passage spread <= 1 s, and every
arrival within 1 s of the plan where the airspeed range allows it. Whether it does is computed
here, apart from the controller: the true airspeed that gives the planned ground speed along the
planned path in the wind, at every point of every route, inside the SITL plane's range
(AIRSPEED_MIN 10 .. AIRSPEED_MAX 30 m/s EAS, plane.parm) and the plan's (5..25 m/s) with 1 m/s to
spare. Where it does not
(the plan is made in still air, and a tailwind can ask for less than AIRSPEED_MIN), the fleet
must keep its relative timing (arrivals within 1 s of each other) and the CLI must report the
arrival's deviation (its prediction within 2 s of the measured one) and exit non-zero.

Flown at ARDUPILOT_SITL_SPEEDUP=3: a host that cannot hold the instances at the stated rate shifts
every timed figure (at x10 on a loaded 2-core host they ran x4.9-6.9), so the test first checks
that each instance's sim ran within 5 % of the stated rate.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import test_sitl_fleet_flight as flight
from sitl_harness import (
    SitlInstance,
    speedup,
)

#: issue 9's goals
A_SPREAD_GOAL_S = 1.0
#: SIM_WIND_T 1: the wind the same at every height (ArduPilot SITL.h WindType WIND_TYPE_NO_LIMIT;
#: the default 0 is a square-root profile below SIM_WIND_T_ALT, 60 m)
WIND_UNIFORM = 1
ARRIVAL_GOAL_S = 1.0
#: the SITL plane's airspeed range (plane.parm, EAS) as true airspeed at the site (150 m AMSL,
#: ISA: x1.0074), and the margin asked of a wind the range "allows"
SITL_TAS_RANGE_MS = (10.0 * 1.0074, 30.0 * 1.0074)
MARGIN_MS = 1.0


def range_allows(plan: Any, wind_ms: float, from_deg: float) -> bool:
    """Every point of every planned route flyable at its planned ground speed in the wind
    inside the airspeed ranges: TAS = |v t - W| (t the path's unit tangent, W the air's
    velocity), checked on the path's 2 m samples at the trajectory's speeds."""
    toward = np.radians(from_deg + 180.0)
    we, wn = wind_ms * np.sin(toward), wind_ms * np.cos(toward)
    for v in plan.vehicles:
        # the keeper commands inside both the vehicle's range and the plan's aircraft range
        lo = max(SITL_TAS_RANGE_MS[0], v.aircraft.speed.min_ms)
        hi = min(SITL_TAS_RANGE_MS[1], v.aircraft.speed.max_ms)
        samples = v.path.sample_spacing(2.0)
        speed = np.interp(samples.s_m, v.trajectory.s_m, v.trajectory.v_ms)
        tas = np.hypot(speed * np.cos(samples.heading_rad) - we,
                       speed * np.sin(samples.heading_rad) - wn)  # fmt: skip
        if np.min(tas) < lo + MARGIN_MS or np.max(tas) > hi - MARGIN_MS:
            return False
    return True


def _set_param(instance: SitlInstance, name: str, value: float) -> None:
    link = instance.control
    assert link is not None
    for _ in range(5):
        link.drain(source_system=instance.sysid, source_component=1, types=("PARAM_VALUE",))
        link.send_param_set(instance.sysid, 1, name, value)
        msg = link.recv(
            ("PARAM_VALUE",), source_system=instance.sysid, source_component=1, timeout_s=2.0,
            condition=lambda m: str(m.param_id).rstrip("\x00") == name,
        )  # fmt: skip
        if msg is not None and abs(float(msg.param_value) - value) < 1e-3:
            return
    raise AssertionError(f"{name} = {value} not acknowledged by SITL instance {instance.index}")


class GuardRefused(Exception):
    """The wind guard refused the whole fleet's release (nothing was released)."""

    def __init__(self, reason: str, exit_status: int):
        super().__init__(reason)
        self.reason, self.exit_status = reason, exit_status


def fly_keep_time(
    arduplane: Path,
    tmp_path: Path,
    wind_ms: float,
    from_deg: float,
    case: str = "paper_case3",
    scenario_wind: bool = True,
) -> dict[str, Any]:
    """Fly a bundled case in the wind (SIM_WIND on every instance before arming; in the
    scenario's `wind:` too unless ``scenario_wind`` is False: the controller alone), released
    and kept by `start --keep-time`; the fleet-flight harness's report."""
    scenario_file = flight._scenario_file(case, tmp_path)
    if wind_ms > 0 and scenario_wind:
        with scenario_file.open("a", encoding="utf-8") as fh:
            fh.write(f"\nwind: {{speed: {wind_ms:g}, from_deg: {from_deg:g}}}\n")
    cli: dict[str, Any] = {}
    keep_log = tmp_path / "keep.jsonl"

    def prepare(fleet: list[SitlInstance]) -> None:
        for instance in fleet:  # the whole flight in the wind, holds included
            _set_param(instance, "SIM_WIND_DIR", from_deg)
            _set_param(instance, "SIM_WIND_SPD", wind_ms)
            # the stated wind at every height: SITL's default (SIM_WIND_T 0) scales it by
            # sqrt(h / 60 m) below 60 m, so holds placed at 40 m circled in 8.2 m/s of a "10 m/s"
            # wind (found 2026-12-18; every flight before flew that profile)
            _set_param(instance, "SIM_WIND_T", WIND_UNIFORM)

    def release(_config: Any, _missions: Any, fleet_file: Path) -> Any:
        command = [sys.executable, "-m", "clotho_mission", "start", "--fleet", str(fleet_file),
                   "--keep-time", "--time-scale", str(speedup()), "--json",
                   "--keep-log", str(keep_log)]  # fmt: skip
        src = str(Path(__file__).resolve().parents[1] / "src")
        env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
        done = subprocess.run(command, capture_output=True, text=True, timeout=900, env=env)
        out = json.loads(done.stdout[done.stdout.index("{") :])
        rel = out["vehicles"]
        refused = {r["id"]: r.get("error") for r in rel if not r["acknowledged"]}
        guard = {e for e in refused.values() if e and "breaks the plan's relative timing" in e}
        if guard and len(refused) == len(rel):  # the wind guard held the whole fleet
            raise GuardRefused(guard.pop(), done.returncode)
        assert not refused, (refused, done.stderr[-2000:])
        common = {float(r["predicted_a_utc_s"]) for r in rel}
        assert len(common) == 1, rel  # one T0 for the fleet
        cli.update(cli_rc=done.returncode, cli=out)
        return {r["id"]: float(r["sent_at_utc_s"]) for r in rel}, common.pop(), cli

    plan, report = flight.fly_fleet(arduplane, tmp_path, scenario_file, release, prepare)
    report["range_allows"] = range_allows(plan, wind_ms, from_deg)
    given = "given" if scenario_wind or wind_ms == 0 else "not given (controller alone)"
    report.update(case=case, release=f"timed + keep-time, wind {wind_ms:g} m/s from "
                  f"{from_deg:g}, scenario wind {given}")  # fmt: skip
    for m in report["vehicles"].values():
        m["B_vs_schedule_s"] = m["A_passage_common_s"] + m["arrival_error_s"]
    target = os.environ.get("ARDUPILOT_SITL_REPORT")
    if target and keep_log.exists():  # the keeper's record of the flight, beside the report
        label = "".join(c if c.isalnum() or c in "-_." else "_" for c in report["release"])
        Path(target).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(keep_log, Path(target) / f"keep_{case}_{label}.jsonl")
    flight._print_report(report)
    for vid, m in report["vehicles"].items():
        print(f"  {vid}: B against the schedule {m['B_vs_schedule_s']:+.2f} s")
    print("  keep-time summary:", report["cli"].get("summary"))
    return report


@pytest.mark.parametrize(
    ("wind_ms", "from_deg"),
    [
        # flown 2026-12-17 at speedup 3 with the run-in kept and positions timed at reception:
        # still air A spread 0.03 s, B +0.24..+0.34 s, closest 40.8 m (hold/hold); 10 m/s from 0:
        # 0.12 s, +0.14..+0.36 s, 31.1 m (route/route); from 90: 0.11 s, +0.50..+0.61 s, 27.7 m;
        # from 270: 0.07 s, +0.07..+0.21 s, 30.0 m (before those fixes: A spread 0.72-0.88 s in
        # still air, 2.28 / 25.4 / 0.78 s from 0 / 90 / 270)
        # flown again on the keeper's predictor (136a860, speedup 3, 2026-12-18, session 14):
        # still A 0.08 s, B +0.28..+0.37 s, 42.0 m; from 90 0.11 s, +0.63..+0.86 s, 27.7 m;
        # from 180 0.14 s, +0.38..+0.64 s, 48.5 m; from 270 0.13 s, +0.06..+0.20 s, 55.4 m
        pytest.param(0.0, 0.0, id="still"),
        pytest.param(10.0, 0.0, id="10ms_from0"),
        pytest.param(10.0, 90.0, id="10ms_from90"),
        # from 180: A spread 1.96 s with the run-in's reference at the join's speed (uav2 joined
        # still gaining speed, 1.79 s early); with the reference from the join to A at T0
        # (4a40135): 0.16 s, B +0.35..+0.69 s, closest 31.7 m (hold/hold)
        pytest.param(10.0, 180.0, id="10ms_from180"),
        pytest.param(10.0, 270.0, id="10ms_from270"),
    ],
)
def test_fleet_keeps_time_in_wind(
    arduplane: Path, tmp_path: Path, wind_ms: float, from_deg: float
) -> None:
    _assert_issue9_goals(fly_keep_time(arduplane, tmp_path, wind_ms, from_deg))


#: flown 2026-12-17 at speedup 3 with the vehicles' WIND asked for, the run-in kept and the
#: positions timed at reception (first flights: the release predicted in still air, A missed by
#: 11-215 s): the range does not allow from 0, 90 and 270, the fleet kept together
@pytest.mark.parametrize(
    "from_deg",
    [
        # A spread 0.08 s; clock down to x0.83: B +24.08..+24.30 s together, predicted +24.2 s.
        # On 52d6840 (session 14): A 0.19 s, B +7.30..+7.43 s together, predicted +7.1 s
        pytest.param(0.0, id="0.0"),
        # A spread 0.44 s; x0.81: B +28.76..+28.90 s together, predicted +29.0 s
        pytest.param(90.0, id="90.0"),
        # A spread 0.06 s; the range allows: B +0.27..+0.65 s, exit 0
        pytest.param(180.0, id="180.0"),
        # a tailwind beyond the airspeed range: met on 65fc19f (2026-12-17, the keeper
        # answering each speed item's MISSION_ITEM_REACHED at once): A spread 0.03 s, the clock
        # up to x1.47, B -24.77..-24.63 s together (0.15 s apart; predicted -24.9 s), closest
        # 30.2 m. Before (1f2233f): B 1.06 s apart, uav3 held at its floor ahead of the others.
        # On 52d6840 (session 14): A 0.04 s, B -22.33..-22.07 s together, predicted -22.4 s
        pytest.param(270.0, id="270.0"),
    ],
)  # fmt: skip
def test_fleet_keeps_time_in_a_wind_the_scenario_does_not_give(
    arduplane: Path, tmp_path: Path, from_deg: float
) -> None:
    """The same goals in 10 m/s that only the aircraft meet (the plan made in still air): the
    controller and the shared clock alone."""
    report = fly_keep_time(arduplane, tmp_path, 10.0, from_deg, scenario_wind=False)
    _assert_issue9_goals(report)


# flown 2026-12-17 (4a40135, speedup 3), not given, every goal met: A spread 0.07-0.15 s; B
# +0.16..+0.29 / +0.29..+0.40 / +0.05..+0.13 s from 0 / 90 / 180; from 270 (a tailwind beyond the
# range) -7.61..-6.84 s together, predicted -7.1 s, exit 1; closest 30.0 m (hold/hold). Given
# (9befc2a), every goal met: A spread 0.03-0.07 s, B +0.15..+0.60 s, closest 33.1 m (route/route)
@pytest.mark.parametrize("scenario_wind", [True, False], ids=["given", "not_given"])
@pytest.mark.parametrize("from_deg", [0.0, 90.0, 180.0, 270.0])
def test_fleet_keeps_time_in_6ms(
    arduplane: Path, tmp_path: Path, from_deg: float, scenario_wind: bool
) -> None:
    """Issue 9's goals in 6 m/s from four directions, the wind in the scenario or not."""
    report = fly_keep_time(arduplane, tmp_path, 6.0, from_deg, scenario_wind=scenario_wind)
    _assert_issue9_goals(report)


@flight.TEN_AIRCRAFT
@pytest.mark.parametrize(
    "from_deg",
    [
        # 2026-12-17, 3e40758: the wind guard held the fleet (measured 9.5 m/s from 360; uav1
        # and uav2 predicted 10.8 m apart at t = 84 s on the shared clock). Flown before the
        # guard (3ed25fe): A spread 2.56 s, uav6 and uav10 6.9 m apart on the route at t = 92 s.
        # Held again (52d6840, 2026-12-18, session 14): 9.9 m/s from 0 measured, uav1 and uav2
        # predicted 0.9 m apart at t = 82 s
        pytest.param(0.0, id="0.0"),
        # met (speedup 2, 2026-12-18, session 14, 136a860: the keeper's predictor): into the
        # headwind the range cannot keep the plan; the clock slowed to x0.61 and the fleet kept
        # together: A spread 0.53 s, B +59.30..+59.79 s (0.49 s apart; predicted +59.2 s, exit
        # 1), closest 37.9 m (uav3 / uav4 on their routes; planned 35.0 m). Met on 89dae87
        # (session 15, the wind feed): A 0.65 s, B +59.08..+59.43 s (0.35 s apart; predicted
        # +59.0 s), closest 37.6 m, the clock x0.61-1.00
        pytest.param(90.0, id="90.0"),
        # missed on 136a860 (same day): A spread 1.06 s (uav2 -0.81 s, its release's sensitivity
        # 1.56) and B +19.27..+20.76 s, 1.49 s apart in the order of the fleet (uav1 last): not
        # the shared clock's x0.69-1.22 swing but the final turns through the crosswind, whose
        # change of wind component the low-passed deficit lagged. Met on 973a109 (session 15,
        # control.wind_feed: the triangle's part fed forward 3 s ahead): A 0.45 s, B
        # +19.55..+19.88 s (0.33 s apart; predicted +19.5 s, exit 1), closest 35.6 m, the clock
        # x0.68-1.23 as before
        pytest.param(180.0, id="180.0"),
        # held by the wind guard (136a860, 2026-12-18, session 14): 9.9 m/s from 270 measured,
        # uav4 and uav6 predicted 0.4 m apart at t = 64 s, no clock rate suits every vehicle
        pytest.param(270.0, id="270.0"),
    ],
)  # fmt: skip
def test_ten_aircraft_keep_time_in_a_wind_the_scenario_does_not_give(
    arduplane: Path, tmp_path: Path, from_deg: float
) -> None:
    """The 10-aircraft corridor in 10 m/s the plan does not know, released and kept by `start
    --keep-time`: the same goals (ten instances: ARDUPILOT_SITL_SPEEDUP 2)."""
    try:
        report = fly_keep_time(
            arduplane, tmp_path, 10.0, from_deg, case="paper_case4_10uav", scenario_wind=False
        )
    except GuardRefused as refused:
        # the safe outcome where the measured wind leaves no common clock rate: nothing is
        # released, the command exits 1 and names a pair and the wind to plan with
        print(f"\n  wind guard refused the release (exit {refused.exit_status}): {refused.reason}")
        assert refused.exit_status == 1 and "plan with `wind:" in refused.reason
        return
    _assert_issue9_goals(report)


@flight.TEN_AIRCRAFT
@pytest.mark.parametrize(
    "from_deg",
    [
        # met on the keeper's predictor (speedup 2, 2026-12-18, session 13): A spread 0.36 s,
        # B -0.25..+0.50 s, closest 30.0 m (uav5 / uav6 on their routes; planned 32.9 m); the
        # keeper's route errors of uav6 / uav8 -9..+5 / -8..+10 m; flown again: A 0.55 s, B
        # -0.38..+0.80 s, closest 30.7 m, route errors -24..+13 m; a third time (52d6840, the
        # release read every 30 s, session 14): A 0.68 s, B -0.22..+0.79 s, closest 28.8 m (92
        # readings, 1 refused). Without it, on 686c94f the
        # same day: met by 1.4 m (uav6 / uav8 21.4 m at t = 112 s, their errors -26..+10 and
        # -29..+19 m: sped past the plan after its speed-ups, they overshot its slow-downs)
        # history before the predictor: 10 m/s from 0 given (speedup 2, 2026-12-18, ef23c50): A
        # spread 0.37 s (uav1 +0.25 s, its release's sensitivity 4.25 s per s), B -1.07..+0.63 s,
        # but uav6 / uav8 16.4 m on their routes at t = 112 s (planned 42 m: uav8 up to 30 m off
        # its plan mid-route, the keeper at its floor 12.8 m ahead; cross-track up to 9 m). Before,
        # 10 m/s from 0 given (speedup 2, 2026-12-18, a48fc70, SIM_WIND_T 1, releases in the
        # layer's pooled WIND): B -0.38..+0.60 s (exit 0), closest 30.1 m, nine aircraft over A
        # within 0.82 s, but uav1 +12.53 s (its release on a steep stretch, sensitivity 3.5-3.8 s
        # per s in three flights; the clock slowed to 0.72 for it). In SITL's sqrt profile: own
        # estimates (1421758) A 0.84 s, B -0.39..-0.11 s, but uav6 / uav8 15.4 m on their routes;
        # estimates pooled across layers (010eb05) uav3 (at 40 m) -35 s, 9.3 m. Before, 10 m/s from
        # 0 given (speedup 2, 2026-12-18, cc0e05e): B -0.50..+0.07 s, but A spread 2.57 s (uav3
        # +2.48 s: predicted 76.5 s from its release to A, flew 78.5 s; its release's sensitivity
        # 3.6 s per s) and uav6 / uav8 18.7 m apart on their routes at t = 109.5 s (cross-track up
        # to 10 m). Before: 10 m/s from 0 given (speedup 2, 2026-12-18, b328c18: the clock's bounds
        # by the wind triangle, 1 m/s of headroom): B -0.46..+0.51 s, closest 20.001 m (uav5/uav6),
        # but A spread 9.78 s: uav1 and uav10 passed A 11.0 / 9.9 s late (their release-to-A
        # predictions 11 s short) and the clock slowed to 0.72 for them. Re-flown on e7736d5 (the
        # release on its least sensitive root): A spread 3.42 s (uav3 +2.85 s), B -0.72..+0.55 s,
        # closest 20.015 m. Before (65fc19f): 7.9 m apart, B -17.00..-14.69 s: vehicles the plan
        # slowed to their floor could not slow further when ahead, the clock counting on a deficit
        # a crosswind makes wrong. Met on 973a109 (session 15, the keeper's wind feed): A 0.65 s,
        # B -0.18..+0.37 s (was -0.22..+0.79 s on 52d6840), closest 28.0 m, the clock at 1
        pytest.param(0.0, id="0.0"),
        # met on 3e40758 (speedup 2, 2026-12-17): A spread 0.15 s, B +0.17..+0.34 s, closest
        # 20.2 m (route/route, R_safe 20: by 0.2 m). Twice before (2f99fd7, 9ad2c23) uav8 and
        # uav10 came 3.8 / 4.2 m apart at t = 187 s: into the headwind the plan slows them to
        # 1-2 m/s over the ground at the keeper's floor, and the mission's speed items undid
        # the keeper's 10.8 m/s for 1-2 s each (uav10 flew 12-22 m/s, 60 m ahead). The keeper
        # saw no MISSION_ITEM_REACHED in the flight that met it (why not: not found yet).
        # Met again on b328c18 (2026-12-18, the clock's bounds by the wind triangle, 1 m/s of
        # headroom): A spread 0.15 s, B +0.16..+0.33 s, closest 22.7 m, the clock at 1. Met on
        # the keeper's predictor (session 13): A 0.23 s, B +0.27..+0.41 s, closest 22.6 m
        # (uav5 / uav7 on their routes; planned 24.3 m), the clock at 1
        pytest.param(90.0, id="90.0"),
        # met on the keeper's predictor (speedup 2, 2026-12-18, session 13): A spread 0.56 s,
        # B -0.28..+0.67 s, closest 27.7 m (uav2 / uav3 on their routes; planned 31.1 m), the
        # clock 0.98-1.06. Before (b328c18): A 0.97 s, closest 34.1 m, clock 0.97-1.11, B
        # -0.32..+1.0006 s: uav3 0.6 ms over the 1 s goal (the CLI's own timing of B had it on
        # time, exit 0). Before (65fc19f): B -10.11..-7.47 s, 2.64 s apart
        pytest.param(180.0, id="180.0"),
        # met on a48fc70 (speedup 2, 2026-12-18, SIM_WIND_T 1: the stated wind at every height;
        # each release predicted in its hold layer's pooled WIND): A spread 0.21 s, B -1.22..-0.89 s
        # together (the range does not allow: predicted -0.99 s, exit 1), closest 48.8 m. Before,
        # in SITL's sqrt(h / 60 m) profile (holds at 40 m in 8.2 m/s): 54a3219 A spread 4.00 s
        # (uav6 -5.52 s, the shared clock hastening for it), B -4.12..-3.81 s, 50.8 m; cc0e05e
        # A 2.80 s, B -3.73..-2.77 s, 50.5 m; b328c18 nothing released (holds at 11.4-12.1 m/s
        # EAS never circled); 010eb05 (estimates pooled across layers) A 5.43 s (uav3 at 40 m
        # +4.76 s; the other nine within 0.42 s), B -7.41..-5.98 s. On the keeper's predictor
        # (session 13): A 0.21 s, B -0.88..-0.52 s, on time although the range does not allow
        # it (exit 0), closest 50.2 m, the clock 0.98-1.02
        pytest.param(270.0, id="270.0"),
    ],
)  # fmt: skip
def test_ten_aircraft_keep_time_in_wind(arduplane: Path, tmp_path: Path, from_deg: float) -> None:
    """The 10-aircraft corridor in 10 m/s given in the scenario (planned in that wind), released
    and kept by `start --keep-time`: issue 9's goals (ARDUPILOT_SITL_SPEEDUP 2)."""
    report = fly_keep_time(arduplane, tmp_path, 10.0, from_deg, case="paper_case4_10uav")
    _assert_issue9_goals(report)


def _assert_issue9_goals(report: dict[str, Any]) -> None:
    rates = {v: m["sim_rate_release_to_A"] for v, m in report["vehicles"].items()}
    assert all(abs(r / speedup() - 1.0) <= 0.05 for r in rates.values()), rates
    safety = report["safety_distance_m"]
    closest = report["phases"]["by_phase"]
    for vid, m in report["vehicles"].items():
        assert m["pass_A_m"] < 40.0 and m["pass_B_m"] < 40.0, (vid, m)
        assert m["cross_track_m"]["p95"] < 30.0, (vid, m["cross_track_m"])
    assert all(m["min_m"] >= safety for m in closest.values()), closest
    assert report["A_passage_spread_s"] <= A_SPREAD_GOAL_S, report["A_passage_spread_s"]
    late = {v: m["B_vs_schedule_s"] for v, m in report["vehicles"].items()}
    summary = report["cli"]["summary"]
    on_time = all(abs(e) <= ARRIVAL_GOAL_S for e in late.values())
    # range_allows keeps 1 m/s to spare: a fleet on time where it says no met the goal anyway
    if report["range_allows"] or on_time:
        assert on_time, late
        assert report["cli_rc"] == 0, summary  # the CLI's verdict agrees: on time, exit 0
    else:
        # the fleet together (relative timing kept), the moved arrival reported, exit non-zero
        assert max(late.values()) - min(late.values()) <= ARRIVAL_GOAL_S, late
        measured = float(np.mean(list(late.values())))
        assert abs(summary["arrival_deviation_s"] - measured) <= 2.0, (summary, late)
        assert report["cli_rc"] != 0 and summary["late"], summary


@pytest.mark.parametrize(
    "case", ["paper_case3", pytest.param("paper_case4_10uav", marks=flight.TEN_AIRCRAFT)]
)
def test_bundled_case_keeps_r_safe_in_every_phase_with_keep_time(
    arduplane: Path, tmp_path: Path, case: str
) -> None:
    """Issue 8's goals for the bundled cases in still air, released and kept on time by `start
    --keep-time` (the shared schedule clock, closed-loop airspeed from A to B): every pair of
    phases (hold, run-in, route, end loiter) at least R_safe apart as flown on the common clock,
    over ARDUPILOT_SITL_POST_ARRIVAL_S after the last arrival (issue 8: 600), and no aircraft
    more than 10 m from its planned path between A and B. (Released open-loop, the 10-aircraft
    case misses on its routes: test_sitl_fleet_flight, expected to fail, issue 8.) Flown on
    2026-12-17 (10.8 min recorded after the last arrival): case 3 at x3, 2 flights, closest
    40.8 m (hold/hold, uav2's hold at 130 m) and 44.5 m (route/route, at 160 m), B
    -0.51..-0.31 s against the schedule, cross-track <= 4.1 m;
    the 10-aircraft case at x2, closest 29.7 m (run-in/run-in), route/route 35.3 m, B
    -0.85..-0.21 s, cross-track <= 9.0 m; again with the run-in kept and positions timed at
    reception (3ed25fe, 2 min recorded after the last arrival): A spread 0.08 s, B -0.37..+0.04 s,
    closest 22.5 m (run-in/run-in), cross-track <= 6.0 m."""
    report = fly_keep_time(arduplane, tmp_path, 0.0, 0.0, case=case)
    rates = {v: m["sim_rate_recording"] for v, m in report["vehicles"].items()}
    assert all(abs(r / speedup() - 1.0) <= 0.05 for r in rates.values()), rates
    for vid, m in report["vehicles"].items():
        assert m["pass_A_m"] < 40.0 and m["pass_B_m"] < 40.0, (vid, m)
        assert m["cross_track_m"]["max"] <= flight.PATH_GOAL_M, (vid, m["cross_track_m"])
    phases = report["phases"]
    assert phases["post_arrival_recorded_s"] >= flight.post_arrival_s() - 1.0, phases
    closest = phases["by_phase"]
    assert all(m["min_m"] >= report["safety_distance_m"] for m in closest.values()), closest
