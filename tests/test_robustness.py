"""Monte-Carlo robustness (issue 12): seeded draws that replay bit for bit, engines that agree,
the vectorised fleet flight against the per-vehicle pieces it replaces, the statistics."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest
from tests.robust_reference import simulate_reference

from clotho_mission.cli.main import main
from clotho_mission.control.progress import PathTrack, estimate
from clotho_mission.engine import fleet_model, run_study
from clotho_mission.formats.fleet_plan import write_fleet_plan
from clotho_mission.pipeline import plan_scenario
from clotho_mission.robustness import noise
from clotho_mission.robustness.fleet import project, schedule
from clotho_mission.robustness.flight import simulate
from clotho_mission.robustness.model import ErrorModel, draw
from clotho_mission.robustness.stats import clopper_pearson, summarize
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim.fleet_flight import KeepTime

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

#: two aircraft whose straight paths cross (about a minute of flight: cheap to fly)
CROSSING = """\
version: 1
name: Two aircraft crossing
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 260
  bank_rate_max_deg_s: 10
  speed: {min: 12, max: 25, cruise: 18}
  accel: {min: -0.35, max: 0.9}
planner: {grid_points: 8, directions: 4, margin: 0}
deconfliction: {safety_distance: 20}
vehicles:
  - {id: uav1, start: {east: 0, north: 0}, start_heading: 90, goal: {east: 1000, north: 0},
     goal_heading: 90, altitude: 100}
  - {id: uav2, start: {east: 500, north: -500}, start_heading: 0, goal: {east: 500, north: 500},
     goal_heading: 0, altitude: 100}
mission: {autopilot: ardupilot, end: loiter}
"""
#: only start-time errors: what a release error does, nothing else
START_ONLY = ErrorModel(start_sigma_s=2.0, wind_sigma_ms=0.0, gust_sigma_ms=0.0,
                        tas_sigma_ms=0.0, pos_sigma_m=0.0, pos_sigma_up_m=0.0)  # fmt: skip
NO_ERRORS = replace(START_ONLY, start_sigma_s=0.0)
FIELD = ErrorModel(start_sigma_s=2.0, wind_mean_ms=5.0)  # every term on


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    path = tmp_path_factory.mktemp("crossing") / "crossing.yaml"
    path.write_text(CROSSING, encoding="utf-8")
    plan = plan_scenario(load_scenario(path))
    return plan, fleet_model(plan)


@pytest.fixture(scope="module")
def study(crossing):
    """Seeds 10..13 with every error term on, with time-keeping, in one batch in-process."""
    return run_study(crossing[1], FIELD, KeepTime(), 4, first_seed=10, workers=1)


def _same(a, b):
    for f in ("seeds", "pair_min_m", "pair_t_s", "pair_e_m", "pair_n_m", "arrival_error_s",
              "commands_sent"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for f in ("start_s", "tas_bias_ms", "wind_speed_ms", "wind_from_deg"):
        np.testing.assert_array_equal(getattr(a.draws, f), getattr(b.draws, f), err_msg=f)


def test_a_run_replays_bit_for_bit_on_its_own(crossing, study):
    _, fm = crossing
    alone = simulate(fm, FIELD, [12], KeepTime())
    assert alone.seeds.tolist() == [12]
    row = 2
    np.testing.assert_array_equal(alone.pair_min_m[0], study.pair_min_m[row])
    np.testing.assert_array_equal(alone.pair_t_s[0], study.pair_t_s[row])
    np.testing.assert_array_equal(alone.arrival_error_s[0], study.arrival_error_s[row])
    np.testing.assert_array_equal(alone.commands_sent[0], study.commands_sent[row])
    np.testing.assert_array_equal(alone.draws.start_s[0], study.draws.start_s[row])


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_engine_gives_the_numbers_of_the_in_process_run(crossing, study, engine):
    pytest.importorskip("distributed") if engine == "dask" else None
    _, fm = crossing
    # two workers, one run per task: every run flies in another process than in `study`
    spread = run_study(fm, FIELD, KeepTime(), 4, first_seed=10, engine=engine, workers=2, chunk=1)
    _same(spread, study)


#: a wind of 12 m/s from a fixed side: loops, fly-backs and late vehicles, not only tracking
GALE = ErrorModel(start_sigma_s=5.0, wind_mean_ms=12.0, wind_from_deg=200.0, gust_sigma_ms=2.0)


@pytest.mark.parametrize("keep", [KeepTime(), None], ids=["keep-time", "no-keep-time"])
@pytest.mark.parametrize("em", [FIELD, GALE, NO_ERRORS], ids=["field", "gale", "exact"])
def test_fast_flight_is_the_shared_vehicle_flown_tick_by_tick(crossing, keep, em):
    """The fused, cached flight that drops finished runs gives, bit for bit, the numbers of
    the first version, which steps :func:`clotho_mission.sim.vehicle.step` for every element."""
    _, fm = crossing
    seeds = np.arange(20, 26)
    _same(simulate(fm, em, seeds, keep), simulate_reference(fm, em, seeds, keep))


SHARED = KeepTime(shared_clock=True)


def test_shared_clock_runs_in_a_batch_are_the_runs_flown_alone(crossing):
    _, fm = crossing
    seeds = np.arange(20, 26)
    batch = simulate(fm, GALE, seeds, SHARED)  # runs leave the batch as they finish
    for row, seed in enumerate(seeds):
        alone = simulate(fm, GALE, [seed], SHARED)
        np.testing.assert_array_equal(alone.pair_min_m[0], batch.pair_min_m[row])
        np.testing.assert_array_equal(alone.arrival_error_s[0], batch.arrival_error_s[row])


def test_shared_clock_is_the_one_the_fleet_flight_runs(crossing):
    """In a steady 12 m/s wind neither aircraft can keep its schedule alone; with the shared
    clock both arrive as the per-vehicle fleet flight (sim.fleet_flight.fly, its own clock
    code) has them arrive. The two flights start differently (fly: at A; here: on the run-in
    line, crabbed), hence the tolerance."""
    from clotho_mission.engine import SITL_TUNING
    from clotho_mission.robustness.fleet import IsaEasToTas
    from clotho_mission.sim.airframe import Airframe
    from clotho_mission.sim.fleet_flight import FlightSpec, fly
    from clotho_mission.sim.wind import Wind

    plan, fm = crossing
    steady = replace(NO_ERRORS, wind_mean_ms=12.0, wind_from_deg=200.0, wind_dir_sigma_deg=0.0)
    specs = [
        FlightSpec.of(v) for v in plan.vehicles
    ]
    af = Airframe(airspeed_min_ms=12.0, airspeed_max_ms=25.0, **SITL_TUNING)
    wind = Wind.constant(12.0, 200.0)
    flown = fly(specs, plan.frame, af, wind, SHARED, eas_to_tas=IsaEasToTas(plan.origin.alt_m))
    ours = simulate(fm, steady, [0], SHARED).arrival_error_s[0]
    np.testing.assert_allclose(ours, flown.arrival_error_s, atol=1.0)
    # and it is not the per-vehicle time-keeping: there the first aircraft arrives on time
    own = simulate(fm, steady, [0], KeepTime()).arrival_error_s[0]
    assert abs(own[0] - ours[0]) > 5.0


def test_without_time_keeping_a_start_error_arrives_as_it_left(crossing):
    _, fm = crossing
    base = simulate(fm, NO_ERRORS, [0])
    late = simulate(fm, START_ONLY, np.arange(4))
    shift = late.arrival_error_s - base.arrival_error_s
    assert np.max(np.abs(late.draws.start_s)) > 1.0  # the draws are not all small
    np.testing.assert_allclose(shift, late.draws.start_s, atol=0.2)


def test_time_keeping_takes_out_start_errors_of_two_seconds(crossing):
    _, fm = crossing
    r = simulate(fm, START_ONLY, np.arange(4), KeepTime())
    assert np.max(np.abs(r.draws.start_s)) > 1.0
    assert np.max(np.abs(r.arrival_error_s)) <= 1.0  # the time-keeping goal of issue 9


def test_fleet_projection_is_the_per_vehicle_progress_estimate(crossing):
    plan, fm = crossing
    rng = np.random.default_rng(1)
    vehicle, east, north, s_prev, expect, s_true = [], [], [], [], [], []
    for v, vp in enumerate(plan.vehicles):
        s = rng.uniform(0, vp.path.length_m, 40)
        p = vp.path.sample(s)
        off = rng.uniform(-15, 15, 40)
        e = p.east_m - off * np.sin(p.heading_rad)
        n = p.north_m + off * np.cos(p.heading_rad)
        track = PathTrack.from_path(vp.path, step_m=1.0, back_m=20.0, ahead_m=40.0)
        expect.append(estimate(track, e, n, s - 3.0).s_m)
        s_true.append(s)
        vehicle.append(np.full(40, v))
        east.append(e)
        north.append(n)
        s_prev.append(s - 3.0)
    got = project(fm, *(np.concatenate(x) for x in (vehicle, east, north, s_prev)))
    truth = np.concatenate(s_true)
    np.testing.assert_allclose(np.concatenate(expect), truth, atol=0.05)  # the 1 m reference
    # 5 m pieces: chord error kappa step^2 / 8 plus the offset's projection through the chord's
    # turn, |offset| kappa step / 2, with kappa <= 1 / 260 m and |offset| <= 15 m: 0.16 m
    np.testing.assert_allclose(got.s_m, truth, atol=0.16)


def test_fleet_schedule_is_each_trajectory(crossing):
    plan, fm = crossing
    for t in (-3.0, 0.0, 17.3, 40.05, 55.0, 400.0):
        s, v = schedule(fm, np.arange(fm.vehicles), t)
        for k, vp in enumerate(plan.vehicles):
            s_ref, v_ref, _ = vp.trajectory.state_at(t)
            assert s[k] == pytest.approx(float(s_ref), abs=1e-6)
            assert v[k] == pytest.approx(float(v_ref), abs=1e-9)


def test_draws_have_the_model_spread_and_ignore_the_batch():
    em = ErrorModel(start_sigma_s=2.0, wind_mean_ms=5.0, wind_sigma_ms=1.0, tas_sigma_ms=0.5)
    d = draw(em, np.arange(20000), 3)
    assert np.std(d.start_s) == pytest.approx(2.0, rel=0.03)
    assert np.max(np.abs(d.start_s)) <= 8.0  # clipped at 4 sigma
    assert np.std(d.tas_bias_ms) == pytest.approx(0.5, rel=0.03)
    assert np.mean(d.wind_speed_ms) == pytest.approx(5.0, abs=0.05)
    assert np.hypot(d.wind_e_ms, d.wind_n_ms) == pytest.approx(d.wind_speed_ms)
    one = draw(em, np.array([1234]), 3)
    np.testing.assert_array_equal(one.start_s[0], d.start_s[1234])


def test_counter_noise_is_standard_normal_and_uncorrelated():
    a, b = noise.normal_pair(np.arange(100000), 7, 3)
    assert abs(np.mean(a)) < 0.02 and np.std(a) == pytest.approx(1.0, abs=0.02)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.02
    c = noise.normal(np.arange(100000), 7, 4)  # the next counter: a fresh draw
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.02


@pytest.mark.parametrize(("k", "n"), [(0, 10000), (3, 10000), (52, 1000), (1000, 1000)])
def test_clopper_pearson_is_the_exact_binomial_interval(k, n):
    lo, hi = clopper_pearson(k, n)
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert lo == pytest.approx(ref.low, abs=1e-12)
    assert hi == pytest.approx(ref.high, abs=1e-12)
    if k == 0:  # no loss in n runs: the closed form 1 - (alpha/2)^(1/n)
        assert hi == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-9)


def test_summary_names_the_worst_run_and_counts_losses(crossing, study):
    _, fm = crossing
    s = summarize(fm, study, worst=2)
    assert s.loss_runs == int(np.sum(study.min_m < fm.safety_m))
    worst = s.worst[0]
    assert worst["min_m"] == pytest.approx(float(np.min(study.min_m)))
    assert worst["seed"] == int(study.seeds[np.argmin(study.min_m)])
    doc = s.to_dict()
    assert doc["loss_of_separation"]["method"].startswith("Clopper-Pearson")
    json.dumps(doc)


def test_cli_replay_of_the_worst_run_gives_its_study_numbers(crossing, tmp_path, capsys):
    plan, fm = crossing
    write_fleet_plan(tmp_path / "fleet_plan.json", plan)
    flags = ["--keep-time", "--json", "--start-sigma-s", "2", "--wind-mean-ms", "5"]
    status = main(["robustness", str(tmp_path), "--runs", "2", "--seed", "10", "--workers", "1",
                   *flags])  # fmt: skip
    worst = json.loads(capsys.readouterr().out)["modes"]["keep-time"]["worst_runs"][0]
    assert status == (1 if worst["min_m"] < fm.safety_m else 0)
    plots = tmp_path / "plots"
    argv = ["robustness", str(tmp_path), "--replay", str(worst["seed"]), "-o", str(plots), *flags]
    assert main(argv) == status
    assert (plots / f"replay_{worst['seed']}_keep-time.png").read_bytes()[:4] == b"\x89PNG"
    again = json.loads(capsys.readouterr().out)["modes"]["keep-time"]
    assert again["min_m"] == worst["min_m"]
    assert again["arrival_error_s"] == worst["arrival_error_s"]


def test_study_plots_are_written(crossing, study, tmp_path):
    from clotho_mission.report.robustness_plots import plot_study

    plot_study(tmp_path, crossing[1], {"keep-time": study})
    for name in ("closest_approach.png", "arrival_errors.png", "closest_places.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_cli_refuses_a_negative_sigma(crossing, tmp_path, capsys):
    plan, _ = crossing
    write_fleet_plan(tmp_path / "fleet_plan.json", plan)
    assert main(["robustness", str(tmp_path), "--start-sigma-s", "-1", "--runs", "1"]) == 2
    assert "error model" in capsys.readouterr().err


def test_cli_wind_direction_spread_is_a_flag(crossing, tmp_path, capsys):
    """--wind-dir-sigma-deg 0 flies every run in exactly --wind-from-deg (a wind the plan was
    made for); the default spreads it (20 deg)."""
    plan, _ = crossing
    write_fleet_plan(tmp_path / "fleet_plan.json", plan)
    base = ["robustness", str(tmp_path), "--runs", "3", "--workers", "1", "--no-keep-time",
            "--json", "--wind-mean-ms", "4", "--wind-from-deg", "90"]  # fmt: skip
    main([*base, "--wind-dir-sigma-deg", "0", "--worst", "3"])
    runs = json.loads(capsys.readouterr().out)["modes"]["no-keep-time"]["worst_runs"]
    assert len(runs) == 3 and all(r["wind_from_deg"] == pytest.approx(90.0) for r in runs)
    main([*base, "--worst", "3"])
    runs = json.loads(capsys.readouterr().out)["modes"]["no-keep-time"]["worst_runs"]
    assert any(abs(r["wind_from_deg"] - 90.0) > 1.0 for r in runs)


def test_a_plan_made_in_a_tailwind_flies_open_loop_as_the_per_vehicle_sim_flies_it(tmp_path):
    """Paper case 3 planned in 10 m/s from 270 (ground speeds up to 25 m/s, airspeeds 12-18 m/s)
    and flown open-loop in exactly that wind: the vectorised flight and the per-vehicle fleet
    flight (sim.fleet_flight.fly, its own code) arrive alike, and both on time (the plan's
    airspeeds give its ground speeds). Started at the trajectory's ground speed instead of the
    airspeed in force at A, uav1 arrived 13 s early here."""
    from clotho_mission.engine import SITL_TUNING
    from clotho_mission.robustness.fleet import IsaEasToTas
    from clotho_mission.sim.airframe import Airframe
    from clotho_mission.sim.fleet_flight import FlightSpec, fly
    from clotho_mission.sim.wind import Wind

    text = (MISSIONS / "paper_case3.yaml").read_text(encoding="utf-8")
    path = tmp_path / "case3_wind.yaml"
    path.write_text(text + "\nwind: {speed: 10, from_deg: 270}\n", encoding="utf-8")
    plan = plan_scenario(load_scenario(path))
    fm = fleet_model(plan)
    steady = replace(NO_ERRORS, wind_mean_ms=10.0, wind_from_deg=270.0, wind_dir_sigma_deg=0.0)
    ours = simulate(fm, steady, [0]).arrival_error_s[0]
    specs = [FlightSpec.of(v) for v in plan.vehicles]
    lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
    af = Airframe(airspeed_min_ms=lo, airspeed_max_ms=hi, **SITL_TUNING)
    flown = fly(specs, plan.frame, af, Wind.constant(10.0, 270.0), None,
                eas_to_tas=IsaEasToTas(plan.origin.alt_m))  # fmt: skip
    assert np.all(np.abs(flown.arrival_error_s) <= 0.5), flown.arrival_error_s
    assert np.all(np.abs(ours) <= 0.5), ours
    np.testing.assert_allclose(ours, flown.arrival_error_s, atol=0.3)
