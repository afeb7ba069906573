"""How scenario problems are worded: key paths, values as the user wrote them, "did you mean"."""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterable, Sequence
from typing import Any, get_args

from pydantic import BaseModel

Loc = tuple[str | int, ...]

#: names people write for our keys that difflib would not match
ALIASES = {
    "latitude": "lat",
    "longitude": "lon",
    "lng": "lon",
    "long": "lon",
    "x": "east",
    "y": "north",
    "alt_m": "alt",
    "heading": "start_heading",
    "zones": "no_fly_zones",
    "nfz": "no_fly_zones",
    "obstacles": "no_fly_zones",
    "uavs": "vehicles",
    "aircrafts": "aircraft",
    "turn_radius": "min_turn_radius",
    "r_safe": "safety_distance",
    "roll_rate": "bank_rate_max_deg_s",
}


def key_path(loc: Iterable[str | int]) -> str:
    """('vehicles', 2, 'start_heading') -> 'vehicles[2].start_heading'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def show(value: Any) -> str:
    """A value as the user wrote it (JSON-ish), shortened."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    try:
        text = json.dumps(value, ensure_ascii=False, default=str, separators=(", ", ": "))
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def model_in(annotation: Any) -> type[BaseModel] | None:
    stack = [annotation]
    while stack:
        item = stack.pop()
        if isinstance(item, type) and issubclass(item, BaseModel):
            return item
        stack.extend(get_args(item))
    return None


def fields_at(model: type[BaseModel], loc: Sequence[str | int]) -> list[str]:
    """The keys allowed at ``loc`` inside ``model`` (for "did you mean")."""
    cls = model
    for part in loc:
        if isinstance(part, int):
            continue
        info = cls.model_fields.get(part)
        sub = model_in(info.annotation) if info is not None else None
        if sub is None:
            return []
        cls = sub
    return list(cls.model_fields)


def suggest(word: str, options: Sequence[str]) -> str | None:
    alias = ALIASES.get(word.lower())
    if alias in options:
        return alias
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return close[0] if close else None
