"""Injected time for the fleet code: monotonic time for durations, wall time for `start --at`.

Everything that waits takes a :class:`Clock`, so tests drive time by hand instead of sleeping.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float:
        """Seconds from an arbitrary origin, never going backwards (for durations)."""
        ...

    def time(self) -> float:
        """Wall-clock seconds since the Unix epoch, UTC (for `start --at`)."""
        ...

    def sleep(self, seconds: float) -> None: ...


class SystemClock:
    """The real clock."""

    def monotonic(self) -> float:
        return time.monotonic()

    def time(self) -> float:
        return time.time()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


class ManualClock:
    """A clock that only moves when told to (or when someone sleeps on it): for tests.

    ``sleep`` advances both times at once, so code that waits for a wall-clock moment returns
    immediately and the test can check when it believed it was released.
    """

    def __init__(self, wall_s: float = 1_800_000_000.0, monotonic_s: float = 1000.0):
        self._wall = wall_s
        self._mono = monotonic_s
        self._lock = threading.Lock()
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        with self._lock:
            return self._mono

    def time(self) -> float:
        with self._lock:
            return self._wall

    def sleep(self, seconds: float) -> None:
        with self._lock:
            self.sleeps.append(seconds)
            if seconds > 0:
                self._wall += seconds
                self._mono += seconds

    def advance(self, seconds: float) -> None:
        self.sleep(seconds)
