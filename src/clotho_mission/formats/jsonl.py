"""Append-only JSON Lines logs (the daemon's command log, ``start --keep-log``).

One JSON object per line, written and flushed at once, so a log cut by a kill or a power loss
keeps every line but possibly the last. NaN and infinity are written as null: every line stays
valid JSON for other tools (``json.loads`` of Python's own ``NaN`` token is not portable).
"""

from __future__ import annotations

import json
import math
import threading
from datetime import datetime, timezone
from pathlib import Path
from typing import Any


def utc_iso(seconds: float) -> str:
    """A UTC instant (seconds) as ISO 8601 to the millisecond."""
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat(timespec="milliseconds")


def finite(value: Any) -> Any:
    """``value`` with every non-finite float (also inside dicts, lists, tuples) as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


class JsonLines:
    """Appends one JSON object per line to ``path`` (its folder made), flushed at once;
    thread-safe."""

    def __init__(self, path: Path):
        self.path = path
        self._lock = threading.Lock()
        path.parent.mkdir(parents=True, exist_ok=True)

    def append(self, entry: dict[str, Any]) -> None:
        line = json.dumps(finite(entry), allow_nan=False, default=str)
        with self._lock, self.path.open("a", encoding="utf-8") as handle:
            handle.write(line + "\n")
            handle.flush()

    def entries(self) -> list[dict[str, Any]]:
        """Every line written so far (none if the file does not exist)."""
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        except FileNotFoundError:
            return []
        return [json.loads(line) for line in lines if line.strip()]
