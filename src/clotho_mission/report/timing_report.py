"""The deconfliction report: per-aircraft summary (like the paper's Table 5), per-conflict
decisions, and the pairwise minimum-distance matrix (like Table 7). Pure: values in, rows and
text out; the caller writes files."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from clotho_mission.timing.deconflict import FleetTiming
from clotho_mission.timing.verify import PairSeparation

#: distances below safety distance + this (m) are highlighted, as Table 7 bolds those below 21 m
HIGHLIGHT_MARGIN_M = 1.0


def summary_rows(fleet: FleetTiming) -> list[dict[str, Any]]:
    """One row per aircraft in priority order: path length, reference and planned arrival, delay."""
    rank = {vid: n for n, vid in enumerate(fleet.priority, start=1)}
    rows = []
    for v in sorted(fleet.vehicles, key=lambda v: rank.get(v.id, 0)):
        rows.append(
            {
                "id": v.id,
                "priority": rank.get(v.id),
                "altitude_m": v.altitude_m,
                "length_m": round(v.length_m, 1),
                "reference_speed_ms": round(v.reference_speed_ms, 3),
                "reference_arrival_s": round(v.reference_arrival_s, 2),
                "arrival_s": round(v.arrival_s, 2),
                "delay_s": round(v.delay_s, 2),
                "min_speed_ms": round(float(np.min(v.trajectory.v_ms)), 2),
                "max_speed_ms": round(float(np.max(v.trajectory.v_ms)), 2),
                "conflicts": len(v.conflicts),
                "binaries": v.binaries,
                "status": v.status,
                "solve_time_s": round(v.solve_time_s, 3),
            }
        )
    return rows


def conflict_rows(fleet: FleetTiming) -> list[dict[str, Any]]:
    """One row per resolved conflict: who yields to whom, when, where, how and at what cost."""
    rows = []
    for v in fleet.vehicles:
        for c in v.conflicts:
            rows.append(
                {
                    "vehicle": v.id,
                    "other": c.other,
                    "episode": c.episode,
                    "from_s": round(c.window_s[0], 2),
                    "to_s": round(c.window_s[1], 2),
                    "east_m": round(c.place_en_m[0], 1),
                    "north_m": round(c.place_en_m[1], 1),
                    "choice": c.choice + ("" if c.how == "binary" else f" ({c.how})"),
                    "delay_s": round(c.delay_s, 2),
                    "solve_time_s": round(v.solve_time_s, 3),
                }
            )
    return rows


def distance_matrix(pairs: Sequence[PairSeparation], ids: Sequence[str]) -> np.ndarray:
    """Symmetric matrix of pairwise minimum distances in ``ids`` order (0 on the diagonal)."""
    pos = {v: i for i, v in enumerate(ids)}
    m = np.zeros((len(ids), len(ids)))
    for p in pairs:
        if p.a in pos and p.b in pos:
            m[pos[p.a], pos[p.b]] = m[pos[p.b], pos[p.a]] = p.min_m
    return m


def _table(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(columns) + " |", "|" + "|".join(" --- " for _ in columns) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def render_markdown(
    fleet: FleetTiming, pairs: Sequence[PairSeparation], safety_distance_m: float
) -> str:
    """The report as Markdown: summary, fallbacks tried, conflicts, distance matrix."""
    lines = ["# Time deconfliction", ""]
    lines.append(
        f"Strategy: **{fleet.strategy}**, priority {', '.join(fleet.priority)}. "
        f"Dense minimum separation {min((p.min_m for p in pairs), default=math.inf):.2f} m "
        f"(safety distance {safety_distance_m:g} m). Arrival spread "
        f"{fleet.arrival_spread_s:.1f} s. Deconfliction took {fleet.total_time_s:.2f} s."
    )
    if fleet.reference.common_arrival_s is not None:
        lines.append(f"Common reference arrival: {fleet.reference.common_arrival_s:.1f} s.")
    lines += [f"- note: {n}" for n in fleet.notes]
    lines += ["", "## Arrival times (cf. paper Table 5)", ""]
    rows = summary_rows(fleet)
    lines += _table(
        (
            "UAV",
            "priority",
            "length (m)",
            "ref. speed (m/s)",
            "ref. arrival (s)",
            "arrival (s)",
            "delay (s)",
            "speed range (m/s)",
            "conflicts",
            "solve (s)",
        ),
        [
            (
                r["id"],
                str(r["priority"]),
                f"{r['length_m']:.1f}",
                f"{r['reference_speed_ms']:.2f}",
                f"{r['reference_arrival_s']:.1f}",
                f"{r['arrival_s']:.1f}",
                f"{r['delay_s']:+.1f}",
                f"{r['min_speed_ms']:.1f}..{r['max_speed_ms']:.1f}",
                str(r["conflicts"]),
                f"{r['solve_time_s']:.2f}",
            )
            for r in rows
        ],
    )
    lines += ["", "## Attempts", ""]
    lines += [
        f"- {a.strategy} [{', '.join(a.priority)}]: {'ok' if a.ok else 'failed'}: {a.message}"
        for a in fleet.attempts
    ]
    conflicts = conflict_rows(fleet)
    if conflicts:
        lines += ["", "## Conflicts resolved", ""]
        lines += _table(
            ("UAV", "yields to", "window (s)", "place E/N (m)", "choice", "delay (s)"),
            [
                (
                    c["vehicle"],
                    c["other"],
                    f"{c['from_s']:.1f}..{c['to_s']:.1f}",
                    f"{c['east_m']:.0f} / {c['north_m']:.0f}",
                    c["choice"],
                    f"{c['delay_s']:+.1f}",
                )
                for c in conflicts
            ],
        )
    ids = [v.id for v in fleet.vehicles]
    m = distance_matrix(pairs, ids)
    lines += [
        "",
        f"## Minimum mutual distances (m; bold below {safety_distance_m + HIGHLIGHT_MARGIN_M:g} m, cf. Table 7)",
        "",
    ]
    body = []
    for i, a in enumerate(ids):
        cells = []
        for j in range(len(ids)):
            d = m[i, j]
            text = "0" if i == j else f"{d:.2f}"
            if i != j and d < safety_distance_m + HIGHLIGHT_MARGIN_M:
                text = f"**{text}**"
            cells.append(text)
        body.append([a, *cells])
    lines += _table(["UAV", *ids], body)
    return "\n".join(lines) + "\n"
