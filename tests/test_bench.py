"""The bench registry, the planning suite and `clotho-mission bench`."""

from __future__ import annotations

import json

import pytest

from clotho_mission import bench
from clotho_mission.bench import BenchOptions, BenchTable, load_suites, register, run_suites
from clotho_mission.cli.main import main


def test_planning_suite_registers_itself():
    suites = load_suites()
    assert "planning" in suites
    assert "T1..T12" in suites["planning"].description


def test_registering_two_functions_under_one_name_is_refused():
    @register("test-suite-unique", "a test")
    def first(options: BenchOptions) -> list[BenchTable]:
        return [BenchTable("t", ("a",), [{"a": 1}])]

    register("test-suite-unique", "a test")(first)  # the same function again is fine
    with pytest.raises(ValueError, match="registered twice"):

        @register("test-suite-unique", "another")
        def second(options: BenchOptions) -> list[BenchTable]:
            return []

    assert run_suites(["test-suite-unique"], BenchOptions())["test-suite-unique"][0].rows == [
        {"a": 1}
    ]
    del bench.SUITES["test-suite-unique"]


def test_quick_planning_suite_reports_lengths_against_the_bounds():
    messages: list[str] = []
    (case1, case2, best) = run_suites(
        ["planning"], BenchOptions(repeat=1, quick=True, progress=messages.append)
    )["planning"]
    assert [r["config"] for r in case1.rows] == ["T1", "T5", "T9", "T12"]
    assert messages and "case 1 T1" in messages[0]
    for table, bound in ((case1, 2831.10), (case2, 2954.1)):
        for row in table.rows:
            assert row["length_m"] >= bound
            assert row["ratio"] == pytest.approx(row["length_m"] / bound, abs=1e-4)
            assert row["full_nodes"] >= row["nodes"] > 2
            assert row["time_s"] > 0
            assert set(c for c in table.columns) <= set(row)
    by_case = {r["case"]: r for r in best.rows}
    assert by_case[1]["ratio"] <= 1.005
    assert by_case[2]["ratio"] <= 1.03


def test_bench_command_prints_json(capsys):
    assert main(["bench", "--quick", "--repeat", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "clotho-mission/bench"
    tables = doc["suites"]["planning"]
    assert tables[0]["rows"][0]["config"] == "T1"


def test_bench_command_prints_tables_and_writes_json_and_figures(capsys, tmp_path):
    out = tmp_path / "bench.json"
    figures = tmp_path / "figs"
    argv = ["bench", "--quick", "--repeat", "1", "-o", str(out), "--plots", str(figures)]
    assert main(argv) == 0
    for case in (1, 2):
        assert (figures / f"planning_case{case}.png").read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    assert "Planning, test case 2" in text and "T12" in text
    assert json.loads(out.read_text())["suites"]["planning"][2]["title"] == "Planning, best paths"


def test_bench_command_rejects_an_unknown_suite(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "--suite", "nope"])
    assert exit_.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_plan_wall_suite_times_the_whole_command_by_stage():
    # one zone-field fleet, the command run as a user runs it (a fresh process): the stages it
    # reports and the rest (start-up, imports, files) add up to the wall time it measured
    (table,) = run_suites(["plan_wall"], BenchOptions(repeat=1, quick=True))["plan_wall"]
    (row,) = table.rows
    assert row["case"] == "zone field 1" and row["aircraft"] == 8 and row["ok"]
    stages = [row[f"{s}_s"] for s in ("planning", "deconfliction", "missions", "verification")]
    assert all(s > 0 for s in stages)
    assert abs(sum(stages) + row["other_s"] - row["wall_s"]) < 0.01
    assert row["other_s"] > 0 and row["with_plots_s"] > 0
    assert row["goal_met"] == (row["with_plots_s"] <= 3.0)  # the default command, plots and all
