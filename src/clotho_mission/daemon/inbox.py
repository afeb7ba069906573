"""The inbox folder: a fleet_plan.json (or its vehicle's part) dropped there is taken up.

Writers must rename a complete file in (``cp plan.json inbox/.plan.json.part && mv
inbox/.plan.json.part inbox/plan.json``; ``scp``/``rsync`` to a dot-name and ``mv``): only
``*.json`` names that do not start with a dot are read, so a half-written temporary is never
seen. A file still growing between two polls (a writer that did not rename) is left for the
next poll. A taken file moves to ``inbox/accepted/``; a bad one to ``inbox/rejected/`` with
``<name>.reason.txt`` beside it saying why (and the reason is logged).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path

LOG = logging.getLogger("clotho_mission.daemon")

#: takes the file's bytes and its name; returns None when accepted, else the reason it was refused
Handler = Callable[[bytes, str], "str | None"]


class Inbox:
    def __init__(self, folder: Path):
        self.folder = folder
        self.accepted = folder / "accepted"
        self.rejected = folder / "rejected"
        for path in (folder, self.accepted, self.rejected):
            path.mkdir(parents=True, exist_ok=True)
        self._sizes: dict[str, tuple[int, int]] = {}

    def candidates(self) -> list[Path]:
        """Complete-looking plan files, oldest first (size and mtime unchanged since last poll)."""
        found = []
        for path in self.folder.iterdir():
            if path.name.startswith(".") or path.suffix != ".json" or not path.is_file():
                continue
            stat = path.stat()
            mark = (stat.st_size, stat.st_mtime_ns)
            if self._sizes.get(path.name) == mark:
                found.append((stat.st_mtime_ns, path))
            else:
                self._sizes[path.name] = mark  # seen for the first time, or still changing
        return [p for _, p in sorted(found)]

    def poll(self, handle: Handler) -> list[tuple[str, str | None]]:
        """Hand every complete file to ``handle`` and move it aside. (name, reason or None) each."""
        outcomes = []
        for path in self.candidates():
            self._sizes.pop(path.name, None)
            try:
                data = path.read_bytes()
            except OSError as exc:
                reason: str | None = f"cannot read: {exc}"
            else:
                reason = handle(data, str(path))
            target = (self.accepted if reason is None else self.rejected) / path.name
            os.replace(path, target)
            if reason is not None:
                (self.rejected / (path.name + ".reason.txt")).write_text(reason + "\n")
                LOG.warning("inbox: rejected %s: %s", path.name, reason)
            else:
                LOG.info("inbox: took up %s", path.name)
            outcomes.append((path.name, reason))
        return outcomes
