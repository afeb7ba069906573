"""A pure computation done by a forked child while this process goes on (the ``plan`` command's
idle core after planning).

``Forked(parallel, fn)`` forks this process (when ``parallel``, ``os.fork`` exists and no other
thread runs: forking with threads is unsafe) and the child computes ``fn()`` with everything this
process holds, nothing pickled on the way in; the result comes back pickled through a pipe.
:meth:`Forked.result` returns it, or computes ``fn()`` here when no child ran or the child did
not deliver (it raised, crashed, or its result did not pickle): so a failure is raised here,
exactly as computing it here raises it, and the result is the same either way (``fn`` must be
pure: whatever it changes in the child stays there).
"""

from __future__ import annotations

import os
import pickle
import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")

_NOTHING: Any = object()


class Forked(Generic[T]):
    """``fn()``, computed by a forked child when ``parallel`` (see the module)."""

    def __init__(self, parallel: bool, fn: Callable[[], T]):
        self._fn = fn
        self._pid = -1
        self._read = -1
        self.forked = False
        if parallel and hasattr(os, "fork") and threading.active_count() == 1:
            read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # pragma: no cover - the child
                os.close(read)
                _child(fn, write)
            os.close(write)
            self._pid, self._read, self.forked = pid, read, True

    def result(self) -> T:
        """``fn()``: the child's answer, or computed here (raising what ``fn`` raises)."""
        got = self._collect()
        return self._fn() if got is _NOTHING else got

    def close(self) -> None:
        """Wait for the child, if any, discarding its answer (nothing to do once collected)."""
        self._collect()

    def __del__(self) -> None:
        # never collected (an error elsewhere): closing the pipe ends a child blocked writing
        if self.forked:
            self.forked = False
            os.close(self._read)
            os.waitpid(self._pid, 0)

    def _collect(self) -> Any:
        if not self.forked:
            return _NOTHING
        self.forked = False
        with os.fdopen(self._read, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        if status != 0 or not data:
            return _NOTHING
        try:
            return pickle.loads(data)
        except Exception:  # noqa: BLE001 - compute it here instead
            return _NOTHING


def _child(fn: Callable[[], Any], write: int) -> None:  # pragma: no cover - runs in the fork
    code = 1
    try:
        data = pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(data)
        while view:
            view = view[os.write(write, view) :]
        code = 0
    except BaseException:  # noqa: BLE001 - the parent computes it again and raises it
        pass
    finally:
        os._exit(code)
