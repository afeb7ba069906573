"""QGC WPL 110 files: every sample loads, our files load in pymavlink's MAVWPLoader with the same
items, pass QGC's text-loader rules one by one, and round-trip byte for byte."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavwp

from clotho_mission.errors import FormatError
from clotho_mission.formats.waypoints import (
    format_waypoints,
    home_item_problems,
    parse_waypoints,
    qgc_text_problems,
    read_waypoints,
    write_waypoints,
)
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_JUMP,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    Home,
    MissionItem,
)

SAMPLES = Path(__file__).parent / "data" / "formats_samples"
TEXT_SAMPLES = sorted([*SAMPLES.glob("*.txt"), *SAMPLES.glob("*.waypoints")])
HOME = Home(-35.3632621, 149.1652374, 584.09)


def _items(autopilot: str = "ardupilot") -> list[MissionItem]:
    """A small mission with awkward values: negative lat, lon > 100, 1e-7 digits, speeds."""
    body = [
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_TAKEOFF,
            param1=15.0,
            x=-353632621,
            y=1491652374,
            z=50.0,
        ),
        MissionItem(
            0,
            FRAME_MISSION,
            CMD_DO_CHANGE_SPEED,
            param1=0.0,
            param2=18.25,
            param3=-1.0 if autopilot == "ardupilot" else 0.0,
        ),
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_LOITER_UNLIM,
            param3=80.0,
            x=-353600001,
            y=1491600009,
            z=100.0,
        ),
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_WAYPOINT,
            param2=7.0,
            x=-353500000,
            y=1491500001,
            z=100.0,
        ),
        MissionItem(
            0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT, param2=12.0, x=-1, y=1, z=100.5
        ),
    ]
    if autopilot == "ardupilot":
        body.insert(0, HOME.as_item())
    return [item.with_seq(i) for i, item in enumerate(body)]


# -- samples ---------------------------------------------------------------------------------
EXPECTED_ROWS = {
    "ardupilot_DO_CHANGE_SPEED_mission.txt": 9,
    "ardupilot_TopOfTheWorldShort.waypoints": 24,
    "ardupilot_ap-circuit.txt": 8,
    "qgc_unittest_MissionPlanner.waypoints": 6,
}


@pytest.mark.parametrize("sample", TEXT_SAMPLES, ids=lambda p: p.name)
def test_every_text_sample_loads_like_pymavlink_loads_it(sample: Path):
    loaded = read_waypoints(sample)
    assert len(loaded.items) == EXPECTED_ROWS[sample.name]
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(sample)) == len(loaded.items)
    for ours, theirs in zip(loaded.items, (loader.wp(i) for i in range(loader.count()))):
        assert (ours.seq, ours.frame, ours.command) == (theirs.seq, theirs.frame, theirs.command)
        assert (
            abs(ours.param_list[4] - theirs.x) <= 1e-7
            and abs(ours.param_list[5] - theirs.y) <= 1e-7
        )
        assert ours.z == pytest.approx(theirs.z, abs=1e-6)
        assert ours.param2 == pytest.approx(theirs.param2, abs=1e-6)
    assert loaded.home == Home(loaded.items[0].lat_deg, loaded.items[0].lon_deg, loaded.items[0].z)
    # QGC's loader accepts every sample too (CRLF ones included)
    assert qgc_text_problems(sample.read_bytes().decode()) == []


def test_do_change_speed_sample_reads_speeds_and_frames():
    items = read_waypoints(SAMPLES / "ardupilot_DO_CHANGE_SPEED_mission.txt").items
    speeds = [(i.param1, i.param2) for i in items if i.command == CMD_DO_CHANGE_SPEED]
    assert speeds == [(0.0, 10.0), (0.0, 20.0), (0.0, 15.0)]
    assert items[0].frame == 0 and items[0].z == pytest.approx(584.089966)


def test_px4_numbering_drops_the_home_row():
    f = read_waypoints(SAMPLES / "qgc_unittest_MissionPlanner.waypoints", autopilot="px4")
    assert len(f.items) == 5 and f.items[0].seq == 0
    assert f.home == Home(47.660459, -122.103167, 5.21)


# -- our files in pymavlink ------------------------------------------------------------------
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_our_files_load_in_pymavlink_with_the_same_items(tmp_path: Path, autopilot: str):
    items = _items(autopilot)
    path = tmp_path / "m.waypoints"
    write_waypoints(path, items, autopilot=autopilot, home=HOME)
    loader = mavwp.MAVWPLoader()
    rows = [HOME.as_item(), *items] if autopilot == "px4" else items
    assert loader.load(str(path)) == len(rows)
    for ours, theirs in zip(rows, (loader.wp(i) for i in range(loader.count()))):
        assert theirs.command == ours.command and theirs.frame == ours.frame
        assert (
            abs(theirs.x - ours.lat_deg) <= 1e-7 if ours.frame != FRAME_MISSION else theirs.x == 0
        )
        assert (
            abs(theirs.y - ours.lon_deg) <= 1e-7 if ours.frame != FRAME_MISSION else theirs.y == 0
        )
        assert theirs.z == pytest.approx(ours.z, abs=1e-6)
        assert (theirs.param1, theirs.param2, theirs.param3) == pytest.approx(
            ours.params[:3], abs=1e-8
        )
        assert theirs.autocontinue == 1


def test_coordinates_keep_every_1e7_digit():
    text = format_waypoints(_items())
    assert "\t-35.3632621\t149.1652374\t" in text  # home
    assert "\t-0.0000001\t0.0000001\t" in text  # sign kept for tiny values
    back = parse_waypoints(text).items
    assert [(i.x, i.y) for i in back] == [(i.x, i.y) for i in _items()]


# -- round trips -----------------------------------------------------------------------------
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_write_read_write_is_byte_identical(tmp_path: Path, autopilot: str):
    first = tmp_path / "a.waypoints"
    second = tmp_path / "b.waypoints"
    write_waypoints(first, _items(autopilot), autopilot=autopilot, home=HOME)
    loaded = read_waypoints(first, autopilot=autopilot)
    assert loaded.items == tuple(_items(autopilot))
    write_waypoints(second, loaded.items, autopilot=autopilot, home=loaded.home)
    assert first.read_bytes() == second.read_bytes()


@pytest.mark.parametrize("sample", TEXT_SAMPLES, ids=lambda p: p.name)
def test_samples_rewritten_round_trip_exactly(sample: Path):
    once = format_waypoints(read_waypoints(sample).items)
    assert format_waypoints(parse_waypoints(once).items) == once


def test_px4_do_jump_targets_shift_with_the_home_row():
    items = [*_items("px4"), MissionItem(5, FRAME_MISSION, CMD_DO_JUMP, param1=3.0, param2=1.0)]
    text = format_waypoints(items, autopilot="px4", home=HOME)
    jump_row = text.splitlines()[-1].split("\t")
    assert jump_row[0] == "6" and jump_row[4] == "4.00000000"
    assert parse_waypoints(text, autopilot="px4").items == tuple(items)


# -- the writer's layout: QGC's loader rules, one by one ---------------------------------------
def test_our_file_layout_matches_the_recommendation():
    text = format_waypoints(_items())
    lines = text.split("\n")
    assert lines[0] == "QGC WPL 110"
    assert text.endswith("\n") and not text.endswith("\n\n") and "\r" not in text
    assert all(len(line.split("\t")) == 12 for line in lines[1:-1])
    assert lines[1].split("\t")[:4] == ["0", "0", "0", "16"]  # row 0: home, frame 0
    assert home_item_problems(parse_waypoints(text).items) == []
    assert qgc_text_problems(text) == []


def _rule(problems: list[str], n: int) -> bool:
    return any(p.startswith(f"rule {n}:") for p in problems)


GOOD = format_waypoints(_items())
ROW = GOOD.split("\n")[2]


@pytest.mark.parametrize(
    ("rule", "text"),
    [
        (1, GOOD.replace("QGC WPL 110", "QGC WPL 110 ", 1)),  # trailing space splits to 4 parts
        (1, GOOD.replace("QGC WPL 110", "QGC  WPL 110", 1)),
        (1, GOOD.replace("QGC WPL 110", "QGC WPL 100", 1)),
        (2, GOOD + "\n"),  # a blank line at the end
        (2, GOOD.replace(ROW + "\n", ROW + "\n\n")),  # a blank line between rows
        (2, GOOD.replace(ROW, "# a comment\n" + ROW)),  # comments are not supported
        (2, GOOD.replace(ROW, ROW.replace("\t", " "))),  # spaces instead of TABs
        (2, GOOD.replace(ROW, ROW + "\t")),  # a trailing TAB makes 13 fields
        (3, GOOD.replace(ROW, "1.0" + ROW[1:])),  # toInt("1.0") fails -> 0
        (3, GOOD.replace(ROW, ROW.replace("\t15.00000000\t", "\t15,0\t"))),  # toDouble fails -> 0
        (4, GOOD.replace(ROW, ROW[:-1] + "2")),  # autocontinue 2 reads as false
        (5, "QGC WPL 110\n" + "".join(line + "\n" for line in GOOD.split("\n")[2:-1])),
    ],
)
def test_qgc_text_loader_rules_reject_what_qgc_rejects(rule: int, text: str):
    assert _rule(qgc_text_problems(text), rule), qgc_text_problems(text)


def test_qgc_text_loader_accepts_crlf_and_wpl_120():
    assert qgc_text_problems(GOOD.replace("\n", "\r\n")) == []
    assert qgc_text_problems(GOOD.replace("110", "120", 1)) == []


# -- our reader: tolerant like pymavlink, strict where it is -------------------------------------
def test_reader_is_tolerant_like_pymavlink(tmp_path: Path):
    text = GOOD.replace(ROW, "# comment\n\n" + ROW.replace("\t", "  ")).replace("\n", "\r\n")
    path = tmp_path / "tolerant.txt"
    path.write_bytes(text.encode())
    ours = read_waypoints(path)
    assert ours.items == tuple(_items())
    assert mavwp.MAVWPLoader().load(str(path)) == len(ours.items)


@pytest.mark.parametrize(
    ("text", "where", "words"),
    [
        ("QGC WPL 100\n", "line 1", "unsupported"),
        ("hello\n", "line 1", "not a QGC WPL"),
        (GOOD.replace(ROW, ROW + "\t9"), "line 3", "expected 12 fields, got 13"),
        (GOOD.replace(ROW, "x" + ROW[1:]), "line 3", "field 1 must be an integer"),
        (
            GOOD.replace(ROW, ROW.replace("\t15.00000000\t", "\tfast\t")),
            "line 3",
            "field 5 must be a number",
        ),
        ("QGC WPL 110\n", "line 2", "row 0 (home)"),
    ],
)
def test_reader_errors_name_file_and_line(text: str, where: str, words: str):
    with pytest.raises(FormatError) as err:
        parse_waypoints(text, file="m.waypoints")
    problem = err.value.problems[0]
    assert (problem.file, problem.key) == ("m.waypoints", where)
    assert words in problem.message
    assert str(err.value).startswith(f"m.waypoints: {where}: ")


def test_unreadable_file_is_a_format_error(tmp_path: Path):
    with pytest.raises(FormatError, match="cannot read"):
        read_waypoints(tmp_path / "missing.waypoints")
    bad = tmp_path / "bad.waypoints"
    bad.write_bytes(b"QGC WPL 110\n\xff\xfe\n")
    with pytest.raises(FormatError, match="not UTF-8"):
        read_waypoints(bad)


def test_wpl_120_gets_a_placeholder_home_for_ardupilot():
    text = "QGC WPL 120\n" + "".join(line + "\n" for line in GOOD.split("\n")[2:-1])
    f = parse_waypoints(text)
    assert f.home is None and f.items[0].seq == 0 and f.items[0].frame == 0
    assert len(f.items) == len(_items())
    assert len(parse_waypoints(text, autopilot="px4").items) == len(_items()) - 1


def test_nan_parameters_survive_a_round_trip():
    item = MissionItem(
        1, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT, param4=math.nan, x=1, y=2, z=3.0
    )
    text = format_waypoints([HOME.as_item(), item])
    back = parse_waypoints(text).items[1]
    assert math.isnan(back.param4) and back.same_as(item)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_a_generated_mission_loads_in_pymavlink_and_qgc(tmp_path: Path, autopilot: str):
    from clotho_mission.formats.qgc_plan import plan_document, plan_problems
    from clotho_mission.geo.frame import EnuFrame
    from clotho_mission.geometry.limits import TurnLimits
    from clotho_mission.geometry.path import Path as GeoPath
    from clotho_mission.geometry.segments import Segment
    from clotho_mission.geometry.turns import make_turn
    from clotho_mission.mission import build_mission
    from clotho_mission.scenario.model import (
        AccelLimits,
        Aircraft,
        LandSettings,
        MissionSettings,
        Origin,
        SpeedLimits,
        TakeoffSettings,
    )
    from clotho_mission.timing.trajectory import constant_speed

    turn = make_turn(0.3, 2.2, TurnLimits(1 / 260, 1e-4))
    segs = [
        Segment.line(
            -turn.offset_m * math.cos(0.3) - 900.0 * math.cos(0.3),
            -turn.offset_m * math.sin(0.3) - 900.0 * math.sin(0.3),
            0.3,
            900.0,
        ),
        *turn.placed_at(0.0, 0.0),
    ]
    e, n, h, _ = segs[-1].end
    path = GeoPath.from_segments([*segs, Segment.line(e, n, h, 700.0)])
    aircraft = Aircraft(
        1 / 260, 1e-4, 260.0, 30.0, 10.0, SpeedLimits(12.0, 25.0, 18.0), AccelLimits(-1.0, 1.0)
    )
    settings = MissionSettings(
        autopilot=autopilot,
        end="land",
        land=LandSettings(0.0, -3000.0, -math.pi / 2),
        takeoff=TakeoffSettings(),
    )
    frame = EnuFrame(Origin(-35.3632621, 149.1652374, 584.0))
    mission = build_mission(
        "uav1", path, constant_speed(path.length_m, 18.0), 120.0, settings, frame, [], aircraft
    )
    target = tmp_path / "uav1.waypoints"
    write_waypoints(target, mission.items, autopilot=autopilot, home=mission.home)
    rows = (
        list(mission.items)
        if autopilot == "ardupilot"
        else [mission.home.as_item(), *mission.items]
    )
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(target)) == len(rows)
    for ours, theirs in zip(rows, (loader.wp(i) for i in range(loader.count()))):
        assert (theirs.command, theirs.frame) == (ours.command, ours.frame)
        assert (
            abs(theirs.x - ours.param_list[4]) <= 1e-7
            and abs(theirs.y - ours.param_list[5]) <= 1e-7
        )
        assert theirs.z == pytest.approx(ours.z, abs=1e-6) and theirs.param2 == pytest.approx(
            ours.param2, abs=1e-8
        )
    assert qgc_text_problems(target.read_text()) == []
    assert read_waypoints(target, autopilot=autopilot).items == mission.items
    assert plan_problems(plan_document(mission.items, autopilot=autopilot, home=mission.home)) == []
