"""The README's commands are the ones CI runs, so the README never lies."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _command_after(marker: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(rf"<!-- {marker} -->\s*```sh\n(.+?)\n```", text, re.S)
    assert match, f"README.md has no ```sh block after <!-- {marker} -->"
    return match.group(1).strip()


def test_ci_runs_the_readme_test_command_verbatim():
    command = _command_after("test-command")
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert command in ci_lines


def test_readme_run_command_names_a_bundled_scenario():
    command = _command_after("run-command")
    match = re.search(r"clotho-mission plan (\S+)", command)
    assert match, "the run command must call `clotho-mission plan`"
    assert (ROOT / match.group(1)).is_file(), f"{match.group(1)} is not in the repository"


def test_readme_run_command_flies_the_plan_it_made_in_a_wind_keeping_time():
    """Issue 9 item 6: the run command shows the whole job, not only the planning."""
    command = _command_after("run-command")
    planned = re.search(r"clotho-mission plan \S+ -o (\S+)", command)
    flown = re.search(r"clotho-mission simulate (\S+)(.*)$", command)
    assert planned and flown, "the run command must plan, then `clotho-mission simulate` the plan"
    assert flown.group(1).rstrip("/") == planned.group(1).rstrip("/")
    assert "--keep-time" in flown.group(2) and "--wind-speed" in flown.group(2)
