"""What the daemon keeps on disk: its status (atomically, on every change), the accepted plan, and
the JSONL log of every command it sends to the vehicle.

``state.json`` holds the lifecycle :class:`~.lifecycle.Status`; the accepted plan (the vehicle's
part of the fleet plan, itself a valid fleet_plan.json) is written once beside it as
``<state>.plan.json``. Both go through :mod:`clotho_mission.formats.atomic` (temporary file, fsync,
rename), so a power cut leaves the previous version, never half of one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from clotho_mission.daemon.lifecycle import Status
from clotho_mission.errors import ClothoError
from clotho_mission.formats.atomic import write_text_atomic
from clotho_mission.formats.jsonl import JsonLines, utc_iso

STATE_FORMAT = "clotho-mission/daemon-state"
STATE_VERSION = 1


class StateFileError(ClothoError):
    """The state file exists but cannot be read back: the daemon refuses to guess."""

    exit_status = 2


class StateStore:
    def __init__(self, path: Path):
        self.path = path
        self.plan_path = path.with_name(path.name + ".plan.json")

    def load(self) -> Status | None:
        """The persisted status, or None when there is none yet (first start)."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise StateFileError(f"{self.path}: cannot read: {exc}") from None
        try:
            data = json.loads(text)
            if data.get("format") != STATE_FORMAT or data.get("version") != STATE_VERSION:
                raise ValueError(f"expected format {STATE_FORMAT} version {STATE_VERSION}")
            return Status.from_dict(data["status"])
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise StateFileError(
                f"{self.path}: not a daemon state file ({exc}); move it aside to start afresh"
            ) from None

    def save(self, status: Status) -> None:
        doc = {"format": STATE_FORMAT, "version": STATE_VERSION, "status": status.to_dict()}
        write_text_atomic(self.path, json.dumps(doc, indent=1) + "\n")

    def save_plan(self, document: dict[str, Any]) -> None:
        write_text_atomic(self.plan_path, json.dumps(document) + "\n")

    def load_plan(self) -> dict[str, Any] | None:
        try:
            data = json.loads(self.plan_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            raise StateFileError(
                f"{self.plan_path}: cannot read the accepted plan: {exc}"
            ) from None
        return data if isinstance(data, dict) else None


class CommandLog(JsonLines):
    """Appends one JSON object per line per command sent; flushed at once (survives a kill)."""

    def record(self, t_utc_s: float, vehicle: str, command: str, **fields: Any) -> None:
        entry = {"t_utc": utc_iso(t_utc_s), "t_utc_s": round(t_utc_s, 3), "vehicle": vehicle}
        entry["command"] = command
        entry.update(fields)
        self.append(entry)
