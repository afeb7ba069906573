"""The messages one MAVLink source sent that nobody has read yet, kept per message type.

One queue per source held every type together, so a stream nobody reads (ATTITUDE at 50 Hz,
the peers' clock broadcasts) pushed the rare, awaited ones (MISSION_ITEM_REACHED, COMMAND_ACK)
off its end within seconds, and every read scanned up to the whole queue. Here each type has its
own bounded queue (:data:`PER_TYPE`), and a read over several types takes the oldest of them by
arrival order. Not thread-safe by itself: the link holds its lock around every call.
"""

from __future__ import annotations

import collections
import itertools
from collections.abc import Callable, Collection, Iterable
from typing import Any

Message = Any  # a pymavlink MAVLink_message

#: messages kept per type and source before the oldest fall off
PER_TYPE = 512


class Inbox:
    """Unread messages of one source: per type, oldest first, each with its arrival number."""

    def __init__(self, per_type: int = PER_TYPE) -> None:
        self._per_type = per_type
        self._queues: dict[str, collections.deque[tuple[int, Message]]] = {}
        self._arrivals = itertools.count()

    def put(self, msg: Message) -> None:
        mtype = msg.get_type()
        queue = self._queues.get(mtype)
        if queue is None:
            queue = self._queues[mtype] = collections.deque(maxlen=self._per_type)
        queue.append((next(self._arrivals), msg))

    def take(
        self, types: Collection[str], condition: Callable[[Message], bool] | None = None
    ) -> Message | None:
        """Remove and return the oldest message of one of ``types`` that meets ``condition``
        (None: any), or None."""
        best: tuple[int, str, int] | None = None  # (arrival, type, index in its queue)
        for mtype in types:
            queue = self._queues.get(mtype)
            if not queue:
                continue
            for i, (arrival, msg) in enumerate(queue):
                if best is not None and arrival > best[0]:
                    break  # this queue's rest is newer than the best found
                if condition is None or condition(msg):
                    best = (arrival, mtype, i)
                    break
        if best is None:
            return None
        queue = self._queues[best[1]]
        _, msg = queue[best[2]]
        del queue[best[2]]
        return msg

    def drain(self, types: Iterable[str] | None = None) -> int:
        """Forget the messages of ``types`` (None: all); how many."""
        names = list(self._queues) if types is None else list(types)
        n = 0
        for mtype in names:
            queue = self._queues.get(mtype)
            if queue:
                n += len(queue)
                queue.clear()
        return n
