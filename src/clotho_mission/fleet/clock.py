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


class VehicleClock:
    """The vehicle's time, for a ground side beside a simulator that runs ``scale`` x faster
    than the host (SITL's ``--speedup``, :mod:`clotho_mission.mavlink.sim_flight`).

    ``time()`` is the vehicle's GPS time (SYSTEM_TIME) extrapolated from the last :meth:`anchor`
    at ``scale`` x the host's monotonic clock, so T0, the release and the schedule are all in
    vehicle seconds; ``sleep(s)`` sleeps ``s`` vehicle seconds. ``monotonic()`` stays the host's:
    link timeouts and retries are the link's, in host seconds. Before the first anchor ``time()``
    is the host's wall clock. With ``scale`` 1 and an anchor it is the vehicle's GPS clock.
    """

    def __init__(self, scale: float, base: Clock | None = None) -> None:
        if not scale > 0:
            raise ValueError("the time scale must be positive")
        self.scale = float(scale)
        self._base = base or SystemClock()
        self._anchor: tuple[float, float] | None = None  # (vehicle UTC s, host monotonic s)

    def anchor(self, vehicle_utc_s: float, at_monotonic_s: float | None = None) -> None:
        """The vehicle's GPS time was ``vehicle_utc_s`` at host monotonic ``at_monotonic_s``."""
        at = self._base.monotonic() if at_monotonic_s is None else at_monotonic_s
        self._anchor = (float(vehicle_utc_s), float(at))

    @property
    def anchored(self) -> bool:
        return self._anchor is not None

    def monotonic(self) -> float:
        return self._base.monotonic()

    def time(self) -> float:
        if self._anchor is None:
            return self._base.time()
        utc, at = self._anchor
        return utc + (self._base.monotonic() - at) * self.scale

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self._base.sleep(seconds / self.scale)
