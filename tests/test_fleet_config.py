"""fleet.yaml: good files load into frozen values, every bad one names file, key and expectation."""

from __future__ import annotations

import copy
import dataclasses
import re
import textwrap
from pathlib import Path

import pytest
import yaml
from tests.scenario_doc import scenario_doc, write_doc

from clotho_mission.errors import FleetFileError, ScenarioError
from clotho_mission.fleet.config import LinkSettings, load_fleet
from clotho_mission.scenario.loader import load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "case.yaml").write_text("version: 1\n")
    (tmp_path / "uav3.plan").write_text("{}")
    (tmp_path / "fleet.key").write_bytes(bytes(range(32)))
    (tmp_path / "short.key").write_bytes(b"0123456789")
    return tmp_path


def write(folder: Path, text: str) -> Path:
    path = folder / "fleet.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def problems_of(path: Path) -> list[str]:
    """Each problem as "key: message", without the "(line N)" that test_problems_carry_lines checks."""
    with pytest.raises(FleetFileError) as caught:
        load_fleet(path)
    assert caught.value.exit_status == 2
    return [re.sub(r" \(line \d+\)$", "", f"{p.key}: {p.message}") for p in caught.value.problems]


def test_good_fleet_file_loads_with_defaults_overrides_and_absolute_paths(folder):
    path = write(
        folder,
        """
        scenario: case.yaml
        vehicles:
          uav1: {connection: "tcp:127.0.0.1:5760"}
          uav2: {connection: "udpin:0.0.0.0:14551", sysid: 2, autopilot: px4, timeout_s: 3}
          uav3: {connection: "udpin:0.0.0.0:14551", sysid: 3, compid: 190, mission: uav3.plan, retries: 9}
          uav4: {connection: "/dev/ttyUSB0,57600"}
        link: {timeout_s: 0.5, retries: 2}
        signing: {key_file: fleet.key}
        """,
    )
    fleet = load_fleet(path)
    assert fleet.scenario == folder.resolve() / "case.yaml"
    assert fleet.plan is None
    assert fleet.ids == ("uav1", "uav2", "uav3", "uav4")
    uav1, uav2, uav3, _ = fleet.vehicles
    assert (uav1.sysid, uav1.compid, uav1.autopilot, uav1.mission) == (None, 1, None, None)
    assert uav1.link == LinkSettings(timeout_s=0.5, retries=2)
    assert uav2.link == LinkSettings(timeout_s=3.0, retries=2)
    assert (uav2.sysid, uav2.autopilot) == (2, "px4")
    assert uav3.mission == folder.resolve() / "uav3.plan"
    assert (uav3.compid, uav3.link.retries) == (190, 9)
    assert fleet.signing is not None
    assert fleet.signing.key == bytes(range(32))
    assert fleet.signing.allow_unsigned is False
    assert "key=" not in repr(fleet.signing)  # the secret never reaches a log
    with pytest.raises(dataclasses.FrozenInstanceError):
        uav1.sysid = 5  # type: ignore[misc]


def test_link_defaults_are_the_devguide_values(folder):
    fleet = load_fleet(write(folder, "plan: case.yaml\nvehicles: {a: {connection: 'udp:h:1'}}\n"))
    assert fleet.link == LinkSettings(timeout_s=1.5, retries=5)
    assert fleet.vehicles[0].link == fleet.link
    assert fleet.signing is None


# (fleet file body, exact problems "key: message")
BAD_FILES = [
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'tcp:127.0.0.1:5760', sysid: 300}\n",
        ["vehicles.uav1.sysid: expected an integer in [1, 255], got 300"],
        id="sysid-out-of-range",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'tcp:127.0.0.1:5760', autopilt: px4}\n",
        ['vehicles.uav1.autopilt: unknown key "autopilt"; did you mean "autopilot"?'],
        id="unknown-vehicle-key",
    ),
    pytest.param(
        "scenaro: case.yaml\nvehicles:\n  uav1: {connection: 'tcp:127.0.0.1:5760'}\n",
        [
            'scenaro: unknown key "scenaro"; did you mean "scenario"?',
            "vehicles.uav1.mission: required key is missing: this vehicle has no mission; give "
            "`scenario:` or `plan:` at the top, or a .plan / .waypoints file here",
        ],
        id="unknown-top-key-and-no-mission",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'tcp:127.0.0.1:5760', autopilot: px5}\n",
        ['vehicles.uav1.autopilot: expected one of ardupilot, px4, got "px5"; did you mean "px4"?'],
        id="autopilot-literal",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'tcp:127.0.0.1:5760', timeout_s: 0}\n"
        "link: {retries: many}\n",
        [
            "vehicles.uav1.timeout_s: expected a number of seconds in (0, 60], got 0",
            'link.retries: expected an integer in [0, 100], got "many"',
        ],
        id="timeout-and-retries",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'tpc:127.0.0.1:5760'}\n",
        [
            "vehicles.uav1.connection: expected a link type of tcp, tcpin, udp, udpin, udpout, "
            'udpbcast, got "tpc"; did you mean "tcp"?'
        ],
        id="connection-typo",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udpin:0.0.0.0:99999'}\n",
        ["vehicles.uav1.connection: expected a port in [1, 65535], got 99999"],
        id="connection-port",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'localhost'}\n",
        [
            'vehicles.uav1.connection: expected a pymavlink connection string like "tcp:127.0.0.1:5760", '
            '"udpin:0.0.0.0:14550", "udpout:10.0.0.2:14550" or "/dev/ttyUSB0,57600", got "localhost"'
        ],
        id="connection-shape",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {sysid: 1}\n",
        ["vehicles.uav1.connection: required key is missing"],
        id="connection-missing",
    ),
    pytest.param(
        "scenario: case.yaml\nplan: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1'}\n",
        ["plan: expected either `scenario:` or `plan:`, got both"],
        id="scenario-and-plan",
    ),
    pytest.param(
        "plan: out/fleet_plan.json\nvehicles:\n  uav1: {connection: 'udp:h:1', mission: uav1.mission}\n"
        "  uav2: {connection: 'udp:h:2', mission: nothere.waypoints}\n",
        [
            'plan: expected an existing file, got "out/fleet_plan.json" '
            "(no file {folder}/out/fleet_plan.json)",
            'vehicles.uav1.mission: expected a .plan or .waypoints file, got "uav1.mission"',
            'vehicles.uav2.mission: expected an existing file, got "nothere.waypoints" '
            "(no file {folder}/nothere.waypoints)",
        ],
        id="missing-files",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udpin:0.0.0.0:14551', sysid: 2}\n"
        "  uav2: {connection: 'udpin:0.0.0.0:14551', sysid: 2}\n"
        "  uav3: {connection: 'udpin:0.0.0.0:14551'}\n",
        [
            'vehicles.uav2.sysid: expected a system id of its own on connection "udpin:0.0.0.0:14551" '
            "(vehicles behind one link need distinct ones), got 2 again (also uav1)",
            'vehicles.uav3.sysid: required key is missing: uav3 shares connection "udpin:0.0.0.0:14551" '
            "with uav1, uav2, so its system id must be given",
        ],
        id="shared-link-sysids",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1'}\nsigning: {key_file: short.key}\n",
        [
            "signing.key_file: expected a key of exactly 32 bytes, got 10 bytes in {folder}/short.key "
            "(make one with `head -c 32 /dev/urandom > short.key`)"
        ],
        id="signing-key-length",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1'}\n"
        "signing: {key_file: fleet.key, allow_unsigned: 'no'}\n",
        ['signing.allow_unsigned: expected true or false, got "no"'],
        id="signing-bool",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles: {}\n",
        ["vehicles: expected at least one vehicle, got {}"],
        id="no-vehicles",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles:\n  uav1:\n  2: {connection: 'udp:h:1'}\n",
        [
            "vehicles.uav1: expected a mapping of keys to values, got null",
            "vehicles: expected a key that is a name, got 2",
        ],
        id="vehicle-null-and-int-id",
    ),
    pytest.param(
        "scenario: case.yaml\nvehicles: [uav1, uav2]\n",
        ['vehicles: expected a mapping of keys to values, got ["uav1", "uav2"]'],
        id="vehicles-list",
    ),
    pytest.param(
        "version: 2\nscenario: case.yaml\nvehicles:\n  'uav 1': {connection: 'udp:h:1'}\n",
        [
            "version: expected 1 (the fleet file format this tool reads), got 2",
            "vehicles.uav 1: expected a vehicle id of letters, digits, '_', '-' or '.', got \"uav 1\"",
        ],
        id="version-and-id-chars",
    ),
]


@pytest.mark.parametrize(("body", "expected"), BAD_FILES)
def test_bad_fleet_file_reports_every_problem_exactly(folder, body, expected):
    path = write(folder, body)
    expected = [e.replace("{folder}", str(folder.resolve())) for e in expected]
    assert sorted(problems_of(path)) == sorted(expected)


def test_problems_name_the_file(folder):
    path = write(
        folder, "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1', sysid: 0}\n"
    )
    with pytest.raises(FleetFileError) as caught:
        load_fleet(path)
    assert str(caught.value) == (
        f"{path}: vehicles.uav1.sysid: expected an integer in [1, 255], got 0 (line 3)"
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "expected a mapping with `vehicles:` (and `scenario:` or `plan:`), got an empty file"),
        (
            "- a\n- b\n",
            'expected a mapping with `vehicles:` (and `scenario:` or `plan:`), got ["a", "b"]',
        ),
        # the reason is libyaml's or PyYAML's wording, whichever parses
        ("vehicles: {a: [}\n", "not valid YAML at column 16: "),
    ],
)
def test_unreadable_documents(folder, text, message):
    path = folder / "fleet.yaml"
    path.write_text(text)
    with pytest.raises(FleetFileError) as caught:
        load_fleet(path)
    (problem,) = caught.value.problems
    assert problem.message.startswith(message), problem.message
    assert problem.message == message or problem.file == f"{path}:1"


def test_problems_carry_lines_and_duplicate_keys_are_refused(folder):
    # the same reader as the scenario's: a problem names its line, a repeated key is an error
    # (YAML would silently keep the last vehicle of that id)
    path = write(
        folder,
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1'}\n"
        "  uav1: {connection: 'udp:h:2', sysid: 0}\n",
    )
    with pytest.raises(FleetFileError) as caught:
        load_fleet(path)
    assert [str(p) for p in caught.value.problems] == [
        f"{path}: vehicles.uav1: duplicate key (first on line 3); YAML would silently keep only "
        "the last one (line 4)",
        f"{path}: vehicles.uav1.sysid: expected an integer in [1, 255], got 0 (line 4)",
    ]


def test_missing_fleet_file(tmp_path):
    with pytest.raises(FleetFileError, match="file not found"):
        load_fleet(tmp_path / "nope.yaml")


def test_bundled_fleet_files_load():
    for path in sorted((REPO / "missions").glob("*fleet*.yaml")):
        fleet = load_fleet(path)
        assert fleet.vehicles, path


def test_a_fleet_file_and_a_scenario_word_the_same_mistake_the_same(folder):
    # one formatter for every file the tool reads: same expectation, same value shown, same hint
    fleet = write(
        folder,
        "scenario: case.yaml\nvehicles:\n  uav1: {connection: 'udp:h:1', autopilot: px5, sysid: 1}\n"
        "  uav2: {connection: 'udp:h:2', tiemout_s: 2}\n",
    )
    with pytest.raises(ScenarioError) as caught:
        load_scenario(
            write_doc(
                folder,
                scenario_doc(mission={"autopilot": "px5"}, planner={"marign": 0}),
                "scenario.yaml",
            )
        )
    scenario = {p.key.split(".")[-1]: p.message for p in caught.value.problems}
    ours = {k.split(": ")[0].split(".")[-1]: k.split(": ", 1)[1] for k in problems_of(fleet)}
    strip = re.compile(r" \(line \d+\)$")
    assert strip.sub("", scenario["autopilot"]) == ours["autopilot"]
    assert ours["autopilot"] == 'expected one of ardupilot, px4, got "px5"; did you mean "px4"?'
    assert strip.sub("", scenario["marign"]) == 'unknown key "marign"; did you mean "margin"?'
    assert ours["tiemout_s"] == 'unknown key "tiemout_s"; did you mean "timeout_s"?'


def test_garbage_never_raises_anything_but_fleet_file_error(folder):
    # a sweep of wrong types into every key of a good fleet file
    good = {
        "scenario": "case.yaml",
        "vehicles": {
            "uav1": {"connection": "udpin:0.0.0.0:14551", "sysid": 1, "compid": 1},
            "uav2": {"connection": "udpin:0.0.0.0:14551", "sysid": 2, "mission": "uav3.plan"},
        },
        "link": {"timeout_s": 1.5, "retries": 5},
        "signing": {"key_file": "fleet.key", "allow_unsigned": False},
    }
    path = folder / "fleet.yaml"
    path.write_text(yaml.safe_dump(good))
    assert load_fleet(path).ids == ("uav1", "uav2")
    spots = [(k,) for k in good] + [
        (k, sub) for k, v in good.items() if isinstance(v, dict) for sub in v
    ]
    spots += [("vehicles", vid, key) for vid, v in good["vehicles"].items() for key in v]
    for spot in spots:
        for junk in (None, "x", -1, 0, 3.5, [1], {"a": 1}, True):
            doc = copy.deepcopy(good)
            node = doc
            for part in spot[:-1]:
                node = node[part]
            node[spot[-1]] = junk
            path.write_text(yaml.safe_dump(doc))
            try:
                load_fleet(path)
            except FleetFileError as exc:
                assert exc.problems and all(p.message for p in exc.problems)
