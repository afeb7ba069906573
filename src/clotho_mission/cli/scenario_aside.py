"""``plan``'s scenario, read by a forked child while this process imports the planner.

Reading a scenario needs pydantic, its models' schemas and YAML (about 0.3 s of imports and
validation); the planning processes need numpy, scipy and shapely (about 0.4 s). Neither needs
the other, and nothing after the scenario is read needs pydantic or YAML: so the child reads and
validates the file and sends the :class:`Scenario` back pickled (a few kB), while this process
imports the planner meanwhile. The result is the scenario :func:`load_scenario` returns, the
same values (the tests compare them).

Any failure in the child (a wrong file, a crash, a value that does not pickle) is not reported
from there: :meth:`ScenarioAside.result` then reads the file here, so that a wrong file raises
exactly the :class:`~clotho_mission.errors.ScenarioError` it always did. The child is forked only
where ``os.fork`` exists and no other thread runs (forking with threads is unsafe); otherwise the
file is read here, in :meth:`ScenarioAside.result`.
"""

from __future__ import annotations

import os
import pickle
import threading
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from clotho_mission.scenario.model import Scenario


class ScenarioAside:
    """``load_scenario(path)``, started in a forked child when ``parallel``."""

    def __init__(self, path: str | Path, parallel: bool = True):
        self.path = path
        self.forked = False
        self._pid = -1
        self._read = -1
        if parallel and hasattr(os, "fork") and threading.active_count() == 1:
            self._read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: read, validate, send, leave without running atexit hooks
                os.close(self._read)
                _child(path, write)
            os.close(write)
            self._pid = pid
            self.forked = True

    def result(self) -> Scenario:
        """The scenario, from the child when it read one, else read here (raising what
        :func:`load_scenario` raises)."""
        got = self._collect()
        if got is not None:
            return got
        from clotho_mission.scenario.loader import load_scenario

        return load_scenario(self.path)

    def _collect(self) -> Scenario | None:
        if not self.forked:
            return None
        self.forked = False
        chunks = []
        with os.fdopen(self._read, "rb") as pipe:
            while chunk := pipe.read(1 << 16):
                chunks.append(chunk)
        _, status = os.waitpid(self._pid, 0)
        if status != 0 or not chunks:
            return None
        try:
            scenario = pickle.loads(b"".join(chunks))
        except Exception:  # noqa: BLE001 - anything odd: read the file here instead
            return None
        from clotho_mission.scenario.model import Scenario

        return scenario if isinstance(scenario, Scenario) else None


def _child(path: str | Path, write: int) -> None:  # pragma: no cover - runs in the fork
    code = 1
    try:
        from clotho_mission.scenario.loader import load_scenario

        data = pickle.dumps(load_scenario(path), protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(data)
        while view:
            view = view[os.write(write, view) :]
        code = 0
    except BaseException:  # noqa: BLE001 - the parent reads the file again and reports it
        pass
    finally:
        os._exit(code)
