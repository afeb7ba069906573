"""The helper a caller may offer the timing stage for work that can run meanwhile (pure: only
the types; the ``plan`` pipeline offers a forked child, :class:`clotho_mission.forked.Forked`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, TypeVar

T = TypeVar("T")
T_co = TypeVar("T_co", covariant=True)


class Pending(Protocol[T_co]):
    """A computation under way: its result (computed there or, failing that, here)."""

    def result(self) -> T_co: ...

    def close(self) -> None: ...


class Spawn(Protocol):
    """spawn(fn) starts fn() elsewhere; fn is pure, and its result must be what fn() gives here."""

    def __call__(self, fn: Callable[[], T]) -> Pending[T]: ...
