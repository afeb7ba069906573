"""``QGC WPL 110`` text missions (``.waypoints`` / ``.txt``): Mission Planner, MAVProxy, QGC.

Writer (what QGC's, pymavlink's and Mission Planner's readers all accept; the "writer
recommendation" of the project's reference shared/reference/formats.md §2.2, taken from those
readers' code): the header ``QGC WPL 110``, one row per item with exactly 12 TAB-separated fields,
integers for seq/current/frame/command/autocontinue, param1..4 with 8 decimals (as Mission Planner
writes), latitude/longitude as the exact decimal of their 1e-7 degree integers (7 decimals, so a
round trip is exact), altitude with 6 decimals, LF line endings (what pymavlink's ``mavwp.save``
writes; QGC's ``readLine`` and Mission Planner's reader accept LF and CRLF alike), a newline after
the last row and no blank line, no comments (QGC rejects them). Row 0 is home: ArduPilot's item 0
as is; for PX4 missions (no home item) the writer adds it and shifts every seq (and DO_JUMP target)
by one, as QGC does on export.

Reader: tolerant where pymavlink's ``MAVWPLoader`` is (any whitespace between fields, ``#``
comment lines and blank lines skipped, CRLF), strict where it and QGC are (the header must be
``QGC WPL 110`` — or QGC's old ``QGC WPL 120`` without home — and every row exactly 12 fields,
integers where integers belong). Every problem names the file and line.

:func:`qgc_text_problems` re-states QGC's own text loader (``MissionController::_loadTextMissionFile``
and ``MissionItem::load(QTextStream&)``) rule by rule, so tests can show that our files pass it.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

from clotho_mission.errors import FormatError, Problem
from clotho_mission.formats.atomic import write_text_atomic
from clotho_mission.mission.items import (
    CMD_DO_JUMP,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    LOCAL_FRAMES,
    Home,
    MissionItem,
    deg_to_e7,
)

HEADER_110 = "QGC WPL 110"
HEADER_120 = "QGC WPL 120"
#: line ending of the files we write (documented above)
NEWLINE = "\n"

_INT_FIELDS = (0, 1, 2, 3, 11)
_INT_RE = re.compile(r"^[+-]?\d+$")
_FLOAT_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)


@dataclass(frozen=True)
class WaypointsFile:
    """A loaded text mission: its home (row 0 of a WPL 110 file; None for WPL 120) and the items
    numbered the way ``autopilot`` numbers them (ArduPilot: item 0 is home; PX4: no home item)."""

    home: Home | None
    items: tuple[MissionItem, ...]
    version: int


# -- writing ---------------------------------------------------------------------------------
def _fixed(value: float, decimals: int) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        raise ValueError("a mission file cannot hold an infinite value")
    text = f"{value:.{decimals}f}"
    return "0." + "0" * decimals if text == "-0." + "0" * decimals else text


def _coordinate_text(frame: int, value: int) -> str:
    """x/y as the exact decimal of their integer encoding (1e-7 deg, or 1e-4 m in local frames)."""
    digits = 4 if frame in LOCAL_FRAMES else 7
    sign = "-" if value < 0 else ""
    whole, frac = divmod(abs(int(value)), 10**digits)
    return f"{sign}{whole}.{frac:0{digits}d}"


def _row(item: MissionItem) -> str:
    fields = [
        str(item.seq),
        "1" if item.current else "0",
        str(item.frame),
        str(item.command),
        _fixed(item.param1, 8),
        _fixed(item.param2, 8),
        _fixed(item.param3, 8),
        _fixed(item.param4, 8),
        _coordinate_text(item.frame, item.x),
        _coordinate_text(item.frame, item.y),
        _fixed(item.z, 6),
        "1" if item.autocontinue else "0",
    ]
    return "\t".join(fields)


def _file_rows(
    items: tuple[MissionItem, ...] | list[MissionItem], autopilot: str, home: Home | None
) -> list[MissionItem]:
    """The rows of the file: row 0 home, then the items, numbered 0..n."""
    items = list(items)
    if autopilot == "ardupilot":
        if not items or items[0].seq != 0:
            raise ValueError("an ArduPilot mission starts with its home item (seq 0)")
        rows = items
    elif autopilot == "px4":
        if home is None:
            raise ValueError("a PX4 mission has no home item: pass home= for row 0")
        rows = [home.as_item()]
        for item in items:
            shifted = item.with_seq(item.seq + 1)
            if item.command == CMD_DO_JUMP:  # targets count the home row now
                shifted = replace(shifted, param1=item.param1 + 1)
            rows.append(shifted)
    else:
        raise ValueError(f"unknown autopilot {autopilot!r}")
    return [row.with_seq(i) for i, row in enumerate(rows)]


def format_waypoints(
    items: tuple[MissionItem, ...] | list[MissionItem],
    *,
    autopilot: str = "ardupilot",
    home: Home | None = None,
) -> str:
    """The ``QGC WPL 110`` text for ``items`` (LF line endings, newline after the last row)."""
    rows = _file_rows(items, autopilot, home)
    return "".join(line + NEWLINE for line in [HEADER_110, *(_row(r) for r in rows)])


def write_waypoints(
    path: str | os.PathLike[str],
    items: tuple[MissionItem, ...] | list[MissionItem],
    *,
    autopilot: str = "ardupilot",
    home: Home | None = None,
) -> None:
    """Write a ``.waypoints`` file atomically (see :func:`format_waypoints`)."""
    write_text_atomic(path, format_waypoints(items, autopilot=autopilot, home=home))


# -- reading ---------------------------------------------------------------------------------
def _parse_row(fields: list[str], file: str, where: str) -> MissionItem:
    problems = []
    for i in _INT_FIELDS:
        if not _INT_RE.match(fields[i]):
            problems.append(
                Problem(file, where, f"field {i + 1} must be an integer, got {fields[i]!r}")
            )
    for i in range(4, 11):
        if not _FLOAT_RE.match(fields[i]):
            problems.append(
                Problem(file, where, f"field {i + 1} must be a number, got {fields[i]!r}")
            )
    if problems:
        raise FormatError(problems)
    seq, current, frame, command, autocontinue = (int(fields[i]) for i in _INT_FIELDS)
    p = [float(f) for f in fields[4:11]]
    if any(math.isinf(v) for v in p):
        raise FormatError.single(file, where, "infinite values are not valid mission parameters")
    if not (0 <= command <= 65535 and 0 <= frame <= 255):
        raise FormatError.single(file, where, f"frame {frame} / command {command} out of range")
    return MissionItem.from_param_list(
        seq, frame, command, p, autocontinue=autocontinue == 1, current=current == 1
    )


def parse_waypoints(
    text: str, *, file: str = "<text>", autopilot: str = "ardupilot"
) -> WaypointsFile:
    """Parse ``QGC WPL 110`` (or 120) text; raises :class:`FormatError` naming file and line."""
    if autopilot not in ("ardupilot", "px4"):
        raise ValueError(f"unknown autopilot {autopilot!r}")
    text = text.removeprefix("\ufeff")
    lines = text.split("\n")
    header = lines[0].strip() if lines else ""
    if header == HEADER_110:
        version = 110
    elif header == HEADER_120:
        version = 120
    elif header.startswith("QGC WPL"):
        raise FormatError.single(
            file,
            "line 1",
            f"unsupported waypoint file version {header!r} (expected {HEADER_110!r})",
        )
    else:
        raise FormatError.single(
            file,
            "line 1",
            f"not a QGC WPL mission file: expected the header {HEADER_110!r}, got {header[:40]!r}",
        )
    rows: list[MissionItem] = []
    problems: list[Problem] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue  # pymavlink skips blank lines and comments
        fields = line.split()
        where = f"line {number}"
        if len(fields) != 12:
            problems.append(Problem(file, where, f"expected 12 fields, got {len(fields)}"))
            continue
        try:
            rows.append(_parse_row(fields, file, where))
        except FormatError as exc:
            problems.extend(exc.problems)
    if problems:
        raise FormatError(problems)
    if version == 110:
        if not rows:
            raise FormatError.single(file, "line 2", "a QGC WPL 110 file needs row 0 (home)")
        home_row = rows[0]
        home = Home(home_row.lat_deg, home_row.lon_deg, float(home_row.z))
        if autopilot == "ardupilot":
            items = [r.with_seq(i) for i, r in enumerate(rows)]
            # pymavlink: a Mission Planner home row with command 0 is a NAV_WAYPOINT
            if items[0].command == 0:
                items[0] = replace(items[0], command=CMD_NAV_WAYPOINT)
        else:
            items = []
            for i, r in enumerate(rows[1:]):
                item = r.with_seq(i)
                if item.command == CMD_DO_JUMP:
                    item = replace(item, param1=item.param1 - 1)
                items.append(item)
        return WaypointsFile(home, tuple(items), version)
    # WPL 120: an old QGC file without home. For ArduPilot numbering a placeholder home item is
    # put at seq 0 at the first global item's position (QGC centres its planned home similarly)
    # and DO_JUMP targets move up by one, as QGC's loader does.
    if autopilot == "px4":
        return WaypointsFile(None, tuple(r.with_seq(i) for i, r in enumerate(rows)), version)
    first = next((r for r in rows if r.is_global and (r.x or r.y)), None)
    placeholder = MissionItem(
        0, FRAME_GLOBAL, CMD_NAV_WAYPOINT, x=first.x if first else 0, y=first.y if first else 0
    )
    shifted = [placeholder]
    for i, r in enumerate(rows, start=1):
        item = r.with_seq(i)
        if item.command == CMD_DO_JUMP:
            item = replace(item, param1=item.param1 + 1)
        shifted.append(item)
    return WaypointsFile(None, tuple(shifted), version)


def read_waypoints(path: str | os.PathLike[str], *, autopilot: str = "ardupilot") -> WaypointsFile:
    """Load a ``.waypoints`` / ``.txt`` file (see :func:`parse_waypoints`)."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FormatError.single(name, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError.single(
            name, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    return parse_waypoints(text, file=name, autopilot=autopilot)


# -- QGC's own text loader, rule by rule -------------------------------------------------------
def _qt_lines(text: str) -> list[str]:
    """Lines as QTextStream::readLine returns them until atEnd(): split at LF, a CR before the LF
    dropped; a final LF ends the last line rather than starting an empty one."""
    parts = text.split("\n")
    if parts and parts[-1] == "":
        parts.pop()
    return [p[:-1] if p.endswith("\r") else p for p in parts]


def qgc_text_problems(text: str) -> list[str]:
    """What QGroundControl's text loader would reject or silently misread in ``text``.

    Rules (QGC ``MissionController::_loadTextMissionFile`` and ``MissionItem::load(QTextStream&)``,
    as summarised in shared/reference/formats.md §2.2):

    1. the first line ``split(" ")`` is exactly ``["QGC", "WPL", "110"]`` (or ``"120"``);
    2. every following line, blank ones included, ``split("\\t")`` has exactly 12 fields, else
       "The mission file is corrupted." (so no blank or comment lines, no trailing TAB);
    3. seq/current/frame/command/autocontinue are read with ``toInt()`` (a non-integer silently
       reads as 0) and the rest with ``toDouble()`` (a non-number silently reads as 0);
    4. current and autocontinue are true only when the field equals 1;
    5. in a WPL 110 file row 0 is taken as the planned home position.
    """
    problems: list[str] = []
    lines = _qt_lines(text)
    if not lines:
        return ["empty file"]
    version = lines[0].split(" ")
    if not (
        len(version) == 3
        and version[0] == "QGC"
        and version[1] == "WPL"
        and version[2] in ("110", "120")
    ):
        problems.append(f"rule 1: header {lines[0]!r} is not 'QGC WPL 110' / 'QGC WPL 120'")
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split("\t")
        if len(fields) != 12:
            problems.append(f"rule 2: line {number} has {len(fields)} TAB-separated fields, not 12")
            continue
        for i in _INT_FIELDS:
            if not _INT_RE.match(fields[i]):
                problems.append(
                    f"rule 3: line {number} field {i + 1} {fields[i]!r} is not an integer"
                )
        for i in range(4, 11):
            if not _FLOAT_RE.match(fields[i]):
                problems.append(
                    f"rule 3: line {number} field {i + 1} {fields[i]!r} is not a number"
                )
        for i in (1, 11):
            if _INT_RE.match(fields[i]) and int(fields[i]) not in (0, 1):
                problems.append(
                    f"rule 4: line {number} field {i + 1} is {fields[i]}, read as false"
                )
    if len(version) == 3 and version[2] == "110" and len(lines) > 1:
        first = lines[1].split("\t")
        if len(first) == 12 and _INT_RE.match(first[0]) and int(first[0]) != 0:
            problems.append("rule 5: row 0 (home) is missing: the first row's seq is not 0")
    return problems


def home_item_problems(items: tuple[MissionItem, ...] | list[MissionItem]) -> list[str]:
    """ArduPilot's item 0 convention: NAV_WAYPOINT, frame GLOBAL, valid lat/lon.

    (ArduPilot ``AP_Mission``: item 0 holds home; shared/reference/formats.md §4.1.)
    """
    if not items:
        return ["no items"]
    home = items[0]
    out = []
    if home.command != CMD_NAV_WAYPOINT or home.frame != FRAME_GLOBAL:
        out.append(
            f"item 0 is {home.command_name} frame {home.frame}, not a NAV_WAYPOINT in frame 0"
        )
    if not (-90 <= home.lat_deg <= 90 and -180 <= home.lon_deg <= 180):
        out.append("item 0 latitude/longitude out of range")
    return out


__all__ = [
    "HEADER_110",
    "NEWLINE",
    "WaypointsFile",
    "deg_to_e7",
    "format_waypoints",
    "home_item_problems",
    "parse_waypoints",
    "qgc_text_problems",
    "read_waypoints",
    "write_waypoints",
]
