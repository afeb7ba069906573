"""Links for a fleet: one MAVLink connection per connection string, shared by the vehicles behind it.

Several vehicles behind one radio, router or UDP port share ONE link (two sockets on one port
would steal each other's datagrams); the link tells them apart by system id. Links open lazily,
once, from whichever vehicle thread needs them first; a link that fails to open fails every
vehicle behind it with the same error, without retrying per vehicle.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from clotho_mission.errors import LinkError
from clotho_mission.fleet.clock import Clock, SystemClock
from clotho_mission.fleet.config import FleetConfig, VehicleConfig

LinkOpener = Callable[..., Any]


def _default_opener() -> LinkOpener:
    from clotho_mission.mavlink.link import open_link

    return open_link


class LinkPool:
    """Opens each distinct connection of a fleet once and closes them all at the end."""

    def __init__(
        self, config: FleetConfig, opener: LinkOpener | None = None, clock: Clock | None = None
    ):
        self._config = config
        self._clock = clock or SystemClock()
        self._opener = opener
        self._lock = threading.Lock()
        self._connection_locks: dict[str, threading.Lock] = {}
        self._links: dict[str, Any] = {}
        self._failures: dict[str, LinkError] = {}

    def get(self, connection: str) -> Any:
        """The open link for ``connection`` (raises LinkError if it cannot be opened)."""
        with self._lock:
            lock = self._connection_locks.setdefault(connection, threading.Lock())
        with lock:
            if connection in self._links:
                return self._links[connection]
            if connection in self._failures:
                raise self._failures[connection]
            opener = self._opener or _default_opener()
            try:
                link = opener(
                    connection, clock=self._clock.monotonic, **self._signing_kwargs(connection)
                )
            except LinkError as exc:
                self._failures[connection] = exc
                raise
            except OSError as exc:  # a socket or serial port that cannot be opened
                error = LinkError(f"cannot open {connection}: {exc}")
                self._failures[connection] = error
                raise error from None
            self._links[connection] = link
            return link

    def _signing_kwargs(self, connection: str) -> dict[str, Any]:
        signing = self._config.signing
        if signing is None:
            return {}
        from clotho_mission.mavlink.link import SigningConfig

        # one signing stream per physical link: links of one key are told apart by link_id
        connections = list(dict.fromkeys(v.connection for v in self._config.vehicles))
        link_id = connections.index(connection) % 256 if connection in connections else 0
        return {
            "signing": SigningConfig(
                key=signing.key, allow_unsigned=signing.allow_unsigned, link_id=link_id
            )
        }

    def close(self) -> None:
        with self._lock:
            links, self._links = list(self._links.values()), {}
        for link in links:
            try:
                link.close()
            except Exception:  # closing is best effort: the results are already known
                pass

    def __enter__(self) -> LinkPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def confirm_target(link: Any, vehicle: VehicleConfig, timeout_s: float, clock: Clock) -> Any:
    """The vehicle as its heartbeat describes it (a ``Peer``: sysid, compid, autopilot),
    seen within ``timeout_s``.

    With a sysid in the fleet file, only a heartbeat from that system (and component) counts, so a
    mission never goes to whoever happens to talk on the link; without one, the first vehicle
    heartbeat names it. Raises LinkError naming the vehicle, the connection and what was heard.
    """
    link.send_heartbeat()  # a udpin vehicle learns our address from the first datagram
    deadline = clock.monotonic() + timeout_s
    while True:
        vehicles = [p for p in link.peers() if p.is_vehicle]
        for peer in vehicles:
            if vehicle.sysid is None or (
                peer.sysid == vehicle.sysid and peer.compid == vehicle.compid
            ):
                return peer
        remaining = deadline - clock.monotonic()
        if remaining <= 0:
            break
        link.wait_activity(min(remaining, 0.1))
    heard = sorted({(p.sysid, p.compid) for p in link.peers() if p.is_vehicle})
    others = (
        " (heard only " + ", ".join(f"system {s} component {c}" for s, c in heard) + ")"
        if heard
        else ""
    )
    wanted = (
        f"system {vehicle.sysid} component {vehicle.compid}"
        if vehicle.sysid is not None
        else "any vehicle"
    )
    signing = _signing_hint(link, vehicle)
    if signing:
        raise LinkError(f"{vehicle.id}: {signing} (on {vehicle.connection}, {timeout_s:g} s)")
    raise LinkError(
        f"{vehicle.id}: no heartbeat from {wanted} on {vehicle.connection} within "
        f"{timeout_s:g} s{others}; is the vehicle on, and the connection right?"
    )


def _signing_hint(link: Any, vehicle: VehicleConfig) -> str | None:
    """Why the vehicle's messages were refused, if our signing refused them (else None)."""
    refusals = getattr(link, "signature_refusals", None)
    if refusals is None:
        return None
    for r in refusals():
        if vehicle.sysid is not None and (r.sysid, r.compid) != (vehicle.sysid, vehicle.compid):
            continue
        source = f"system {r.sysid} component {r.compid}"
        if r.wrong_signature:
            return (
                f"{source} answers with signatures from another key ({r.wrong_signature} "
                "message(s) refused; or its signing clock is more than a minute behind): give it "
                "the fleet's key with `clotho-mission signing setup`, or fix signing.key_file"
            )
        if r.unsigned:
            return (
                f"{source} does not sign ({r.unsigned} unsigned message(s) refused: it has no "
                "key): run `clotho-mission signing setup`, or set `signing: {allow_unsigned: true}`"
            )
    return None
