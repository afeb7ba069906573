"""Release a fleet from its hold at one moment: `clotho-mission start`.

The mission skeleton parks each aircraft in a NAV_LOITER_UNLIM hold before its route. Releasing it
means setting its current mission item to the first route item, the first NAV_WAYPOINT after the
hold (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged per vehicle). Nothing is armed here. Every
vehicle is connected and its on-board mission checked first; then all vehicle threads wait at a
barrier for the release moment (``--at``, on an injected clock) and send together, so a
time-deconflicted fleet starts together.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from clotho_mission.errors import ClothoError, MissionError
from clotho_mission.fleet.clock import Clock, SystemClock
from clotho_mission.fleet.config import FleetConfig, VehicleConfig
from clotho_mission.fleet.links import LinkOpener, LinkPool, confirm_target
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.runner import _mission_client, check_autopilot, heartbeat_timeout_for
from clotho_mission.mission.items import MissionItem

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17

#: longest single sleep while waiting for --at, so a long wait stays interruptible
_WAIT_STEP_S = 1.0


@dataclass(frozen=True)
class ReleaseResult:
    """One vehicle's release: which item it was set to, when, and whether it acknowledged."""

    id: str
    seq: int | None
    acknowledged: bool
    sent_at_utc_s: float | None = None
    error: str | None = None
    sysid: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "sysid": self.sysid,
            "seq": self.seq,
            "acknowledged": self.acknowledged,
            "sent_at_utc_s": self.sent_at_utc_s,
            "error": self.error,
        }


def release_item(items: Sequence[MissionItem], vehicle: str = "vehicle") -> int:
    """Index of the first route item: the first NAV_WAYPOINT after the first NAV_LOITER_UNLIM.

    Raises MissionError when the mission has no hold (it would start on its own) or nothing after
    the hold to release to.
    """
    hold = next((i for i, it in enumerate(items) if it.command == MAV_CMD_NAV_LOITER_UNLIM), None)
    if hold is None:
        raise MissionError(
            vehicle,
            "its mission has no NAV_LOITER_UNLIM hold, so there is nothing to release "
            "(plan with `mission: {start: hold}`)",
        )
    for index in range(hold + 1, len(items)):
        if items[index].command == MAV_CMD_NAV_WAYPOINT:
            return index
    raise MissionError(vehicle, f"its mission has no NAV_WAYPOINT after the hold (item {hold})")


def release_fleet(
    config: FleetConfig,
    missions: Mapping[str, VehicleMission] | None = None,
    *,
    at_utc_s: float | None = None,
    clock: Clock | None = None,
    open_link: LinkOpener | None = None,
    heartbeat_timeout_s: float | None = None,
    allow_partial: bool = False,
) -> list[ReleaseResult]:
    """Set every vehicle's current item to its first route item, all at ``at_utc_s`` (or now).

    The release index is found in the mission read back from the vehicle (what it will fly); if
    ``missions`` gives the planned mission, the on-board one must match it, else that vehicle is
    not released. If any vehicle cannot be prepared, none is released (the fleet was
    deconflicted as a whole), unless ``allow_partial``.
    """
    clock = clock or SystemClock()
    vehicles = list(config.vehicles)
    prepared: dict[str, tuple[Any, int, int]] = {}
    results: dict[str, ReleaseResult] = {}
    with LinkPool(config, open_link, clock) as pool:

        def prepare(vehicle: VehicleConfig) -> None:
            sysid = vehicle.sysid
            try:
                link = pool.get(vehicle.connection)
                timeout = heartbeat_timeout_s or heartbeat_timeout_for(vehicle)
                peer = confirm_target(link, vehicle, timeout, clock)
                sysid = int(peer.sysid)
                planned = missions.get(vehicle.id) if missions else None
                rules = check_autopilot(vehicle, planned, peer) if planned else "generic"
                client = _mission_client(link, vehicle, sysid, clock, rules)
                on_board = tuple(client.download())
                if planned is not None:
                    differences = list(client.verify(planned.items, on_board, rules))
                    if differences:
                        raise MissionError(
                            vehicle.id,
                            f"the mission on board differs from the plan ({differences[0]}); "
                            "run `clotho-mission upload` first",
                        )
                seq = release_item(on_board, vehicle.id)
                prepared[vehicle.id] = (client, seq, sysid)
            except ClothoError as exc:
                results[vehicle.id] = ReleaseResult(
                    vehicle.id, None, False, error=_strip(str(exc), vehicle.id), sysid=sysid
                )
            except Exception as exc:  # never let one vehicle stop the others
                results[vehicle.id] = ReleaseResult(
                    vehicle.id, None, False, error=f"unexpected {type(exc).__name__}: {exc}"
                )

        with ThreadPoolExecutor(max_workers=max(1, len(vehicles))) as workers:
            list(workers.map(prepare, vehicles))

        ready = [v for v in vehicles if v.id in prepared]
        if len(ready) < len(vehicles) and not allow_partial:
            missing = ", ".join(v.id for v in vehicles if v.id not in prepared)
            for vehicle in ready:
                _, seq, sysid = prepared[vehicle.id]
                results[vehicle.id] = ReleaseResult(
                    vehicle.id,
                    seq,
                    False,
                    error=f"not released: {missing} not ready (use --partial to release the rest)",
                    sysid=sysid,
                )
            ready = []
        if ready:
            wait_until(at_utc_s, clock)
            barrier = threading.Barrier(len(ready))

            def release(vehicle: VehicleConfig) -> None:
                client, seq, sysid = prepared[vehicle.id]
                barrier.wait()  # all threads leave together: one moment for the fleet
                sent_at = clock.time()
                try:
                    client.set_current(seq)
                    results[vehicle.id] = ReleaseResult(vehicle.id, seq, True, sent_at, None, sysid)
                except ClothoError as exc:
                    results[vehicle.id] = ReleaseResult(
                        vehicle.id, seq, False, sent_at, _strip(str(exc), vehicle.id), sysid
                    )
                except Exception as exc:
                    results[vehicle.id] = ReleaseResult(
                        vehicle.id,
                        seq,
                        False,
                        sent_at,
                        f"unexpected {type(exc).__name__}: {exc}",
                        sysid,
                    )

            with ThreadPoolExecutor(max_workers=len(ready)) as workers:
                list(workers.map(release, ready))
    return [results[v.id] for v in vehicles]


def wait_until(at_utc_s: float | None, clock: Clock) -> None:
    """Sleep on ``clock`` until its wall time reaches ``at_utc_s`` (at once if None or past)."""
    if at_utc_s is None:
        return
    while True:
        remaining = at_utc_s - clock.time()
        if remaining <= 0:
            return
        clock.sleep(min(remaining, _WAIT_STEP_S))


def _strip(message: str, vehicle_id: str) -> str:
    prefix = f"{vehicle_id}: "
    return message[len(prefix) :] if message.startswith(prefix) else message
