"""One retry/backoff policy for whole-vehicle operations, instead of loops sprinkled around.

The mission protocol client already retries single messages (timeout_s x retries). This policy
sits one level up: it repeats a whole operation (an upload that timed out, a vehicle that said
NO_SPACE right after boot or DENIED while another ground station was mid-transfer) after a
growing pause, and only for failures where repeating can help. Time comes from an injected clock,
so the policy is tested without sleeping.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TypeVar

from clotho_mission.fleet.clock import Clock, SystemClock

T = TypeVar("T")

#: MAV_MISSION_RESULT names (and our TIMEOUT) after which a fresh attempt may succeed
TRANSIENT_RESULTS = frozenset(
    {
        "TIMEOUT",
        "NO_SPACE",
        "DENIED",
        "OPERATION_CANCELLED",
        "ERROR",
        "INVALID_SEQUENCE",
        "MISMATCH",
    }
)


def is_transient(error: BaseException) -> bool:
    """True for failures where trying the whole operation again can help.

    Errors the vehicle gives about the content (INVALID_PARAMn, UNSUPPORTED_FRAME, ...) are
    final: sending the same items again would get the same answer.
    """
    return getattr(error, "result", None) in TRANSIENT_RESULTS


@dataclass(frozen=True)
class RetryPolicy:
    """``attempts`` tries in all; pauses of initial_delay_s * backoff**k, at most max_delay_s."""

    attempts: int = 2
    initial_delay_s: float = 1.0
    backoff: float = 2.0
    max_delay_s: float = 8.0
    retryable: Callable[[BaseException], bool] = field(default=is_transient, compare=False)

    def __post_init__(self) -> None:
        if self.attempts < 1:
            raise ValueError("RetryPolicy.attempts must be at least 1")

    def delays(self) -> Iterator[float]:
        """The pause before attempt 2, 3, ... (attempts - 1 values)."""
        delay = self.initial_delay_s
        for _ in range(self.attempts - 1):
            yield min(delay, self.max_delay_s)
            delay *= self.backoff

    def run(
        self,
        operation: Callable[[int], T],
        *,
        clock: Clock | None = None,
        on_retry: Callable[[int, BaseException, float], None] | None = None,
    ) -> T:
        """Call ``operation(attempt)`` (attempt counts from 1) until it returns or fails finally.

        ``on_retry(next_attempt, error, delay_s)`` is told before each pause. The last error is
        re-raised unchanged when attempts run out or the error is not retryable.
        """
        clock = clock or SystemClock()
        pauses = self.delays()
        attempt = 1
        while True:
            try:
                return operation(attempt)
            except Exception as error:
                delay = next(pauses, None)
                if delay is None or not self.retryable(error):
                    raise
                attempt += 1
                if on_retry is not None:
                    on_retry(attempt, error, delay)
                clock.sleep(delay)
