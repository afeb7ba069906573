"""A lossy loopback UDP proxy for tests and measurements: loses, duplicates and reorders datagrams.

Moved out of :mod:`.sim` (which re-exports it); see :class:`LossyProxy`.
"""

from __future__ import annotations

import random
import select
import socket
import threading
import time
from dataclasses import dataclass


@dataclass
class ProxyStats:
    forwarded: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


class LossyProxy:
    """A loopback UDP proxy that loses, duplicates and reorders datagrams (seeded), both ways.

    Datagrams from the ground go to *every* upstream (a shared radio channel: each vehicle hears
    all traffic); datagrams from any upstream go to the ground address learned from its first
    datagram. With ``loss=0`` and several upstreams it is the "several vehicles behind one UDP
    port" router. With ``record`` every ground-to-vehicle datagram is kept in ``ground_datagrams``.
    """

    def __init__(
        self,
        upstream_ports: list[int],
        *,
        loss: float = 0.0,
        duplicate: float = 0.0,
        reorder: float = 0.0,
        seed: int = 0,
        hold_s: float = 0.01,
        record: bool = False,
    ) -> None:
        self.loss, self.duplicate, self.reorder, self.hold_s = loss, duplicate, reorder, hold_s
        self.stats = ProxyStats()
        self.record = record
        self.ground_datagrams: list[bytes] = []
        self._rng = random.Random(seed)
        self._ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._ground.bind(("127.0.0.1", 0))
        self.port = self._ground.getsockname()[1]
        self._ground_addr: tuple[str, int] | None = None
        self._ups: list[tuple[socket.socket, tuple[str, int]]] = []
        for port in upstream_ports:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            self._ups.append((s, ("127.0.0.1", port)))
        # one held datagram per direction and destination, released after the next one or hold_s
        self._held: dict[tuple[int, int], tuple[float, bytes]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)
        self._thread.start()

    @property
    def connection(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def _emit(
        self, key: tuple[int, int], sock: socket.socket, addr: tuple[str, int], data: bytes
    ) -> None:
        rng = self._rng
        if rng.random() < self.loss:
            self.stats.dropped += 1
            return
        copies = 2 if rng.random() < self.duplicate else 1
        self.stats.duplicated += copies - 1
        if key not in self._held and rng.random() < self.reorder:
            self.stats.reordered += 1
            self._held[key] = (time.monotonic() + self.hold_s, data)
            return
        for _ in range(copies):
            sock.sendto(data, addr)
            self.stats.forwarded += 1
        held = self._held.pop(key, None)
        if held is not None:  # the held one goes out after a later one: reordered
            sock.sendto(held[1], addr)
            self.stats.forwarded += 1

    def _flush(self, now: float) -> None:
        for key, (due, data) in list(self._held.items()):
            if now >= due:
                del self._held[key]
                sock, addr = self._dest(key)
                if addr is not None:
                    sock.sendto(data, addr)
                    self.stats.forwarded += 1

    def _dest(self, key: tuple[int, int]) -> tuple[socket.socket, tuple[str, int] | None]:
        direction, index = key
        if direction == 0:
            return self._ups[index]
        return self._ground, self._ground_addr

    def _run(self) -> None:
        socks = [self._ground] + [s for s, _ in self._ups]
        while not self._stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.005)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._ground:
                    self._ground_addr = addr
                    if self.record:
                        self.ground_datagrams.append(data)
                    for i, (up, up_addr) in enumerate(self._ups):
                        self._emit((0, i), up, up_addr, data)
                elif self._ground_addr is not None:
                    i = next(k for k, (s, _) in enumerate(self._ups) if s is sock)
                    self._emit((1, i), self._ground, self._ground_addr, data)
            self._flush(time.monotonic())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for s in [self._ground] + [s for s, _ in self._ups]:
            s.close()

    def __enter__(self) -> LossyProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
