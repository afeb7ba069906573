"""Upload every vehicle's mission in parallel, read it back and compare: only verified counts.

One thread per vehicle (a fleet is tens of vehicles, each waiting on its own radio, so threads
are the simple right tool); vehicles that share a connection share one link (see
:mod:`clotho_mission.fleet.links`). Per vehicle: open/get its link, confirm its system id from a
heartbeat, read its parameters and home and refuse a mission it would not fly as planned
(:mod:`clotho_mission.fleet.truth`), upload, download, compare with the autopilot's known rewrites
(``MissionClient.verify``). A whole upload that failed for a transient reason is repeated under
:class:`~clotho_mission.fleet.retry.RetryPolicy`. One vehicle's failure never stops the others,
and a vehicle whose upload got past MISSION_COUNT but did not verify is reported as holding an
incomplete mission (ArduPilot truncates its stored mission when MISSION_COUNT arrives).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from clotho_mission.errors import ClothoError, MissionError, UploadError
from clotho_mission.fleet.clock import Clock, SystemClock
from clotho_mission.fleet.config import FleetConfig, VehicleConfig
from clotho_mission.fleet.links import LinkOpener, LinkPool, confirm_target
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.retry import RetryPolicy
from clotho_mission.fleet.truth import (
    TruthSource,
    VehicleRefused,
    judge,
    needed_settings,
    read_vehicle_truth,
)
from clotho_mission.mission.items import MissionItem

#: the sentence MissionClient adds to an error when the vehicle may hold a partial mission
_INCOMPLETE = "now holds an incomplete mission: do not fly it; re-run upload"

#: phases a vehicle goes through, in order ("retrying" may repeat upload/download/verify)
PHASES = (
    "connecting",
    "checking",
    "uploading",
    "downloading",
    "verifying",
    "verified",
    "failed",
    "retrying",
)


@dataclass(frozen=True)
class VehicleProgress:
    """One progress event of one vehicle (sent from that vehicle's thread)."""

    vehicle: str
    phase: str
    done: int = 0
    total: int = 0
    message: str = ""


ProgressCallback = Callable[[VehicleProgress], None]


class VerificationMismatch(ClothoError):
    """The mission read back from a vehicle differs from the one sent."""

    exit_status = 1
    result = "MISMATCH"

    def __init__(self, vehicle: str, differences: list[str]):
        self.vehicle = vehicle
        self.differences = differences
        shown = "; ".join(differences[:3]) + (" ..." if len(differences) > 3 else "")
        super().__init__(
            f"{vehicle}: read-back differs from the upload in {len(differences)} place(s): {shown}"
        )


@dataclass(frozen=True)
class VehicleResult:
    """What happened to one vehicle. ``verified`` is the only success.

    ``retries`` counts protocol-level resends of the final attempt plus every repeated whole
    attempt; ``incomplete_on_board`` is True when the vehicle may now hold a partial mission.
    """

    id: str
    items: int
    seconds: float
    retries: int
    verified: bool
    error: str | None = None
    incomplete_on_board: bool = False
    sysid: int | None = None
    attempts: int = 0
    opaque_id: int = 0
    connection: str = ""
    #: seconds of the last attempt's upload + read-back + compare (no link opening, no heartbeat wait)
    transfer_seconds: float = 0.0
    #: what the vehicle's parameters say without refusing (airspeed sensor, L1 tuning, RTL altitude)
    notes: tuple[str, ...] = ()

    @property
    def warning(self) -> str | None:
        if not self.incomplete_on_board:
            return None
        return f"{self.id} now holds an incomplete mission: do not fly it; re-run upload"

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "connection": self.connection,
            "sysid": self.sysid,
            "items": self.items,
            "seconds": round(self.seconds, 3),
            "transfer_seconds": round(self.transfer_seconds, 3),
            "retries": self.retries,
            "attempts": self.attempts,
            "verified": self.verified,
            "opaque_id": self.opaque_id,
            "error": self.error,
            "incomplete_on_board": self.incomplete_on_board,
            "warning": self.warning,
            "notes": list(self.notes),
        }


@dataclass
class _Attempts:
    count: int = 0
    protocol_retries: int = 0
    count_sent: bool = False
    transfer_started: float = 0.0
    transfer_seconds: float = 0.0
    reports: list[Any] = field(default_factory=list)
    notes: tuple[str, ...] = ()


def heartbeat_timeout_for(vehicle: VehicleConfig) -> float:
    """How long to wait for a vehicle's first heartbeat: vehicles beat at 1 Hz, so at least 2.5 s."""
    return max(2.5, vehicle.link.timeout_s * 2)


def upload_fleet(
    config: FleetConfig,
    missions: Mapping[str, VehicleMission | tuple[MissionItem, ...]],
    *,
    progress: ProgressCallback | None = None,
    clock: Clock | None = None,
    policy: RetryPolicy | None = None,
    open_link: LinkOpener | None = None,
    heartbeat_timeout_s: float | None = None,
    truth_source: TruthSource | None = None,
) -> list[VehicleResult]:
    """Upload and verify every vehicle of ``config`` that has a mission in ``missions``.

    Returns one result per vehicle, in fleet-file order. Never raises for a vehicle's failure:
    that vehicle's result carries the error. ``truth_source`` reads a vehicle's parameters and
    home (default :func:`~clotho_mission.fleet.truth.read_vehicle_truth`, over its link).
    """
    clock = clock or SystemClock()
    policy = policy or RetryPolicy()
    notify = progress or (lambda event: None)
    vehicles = [v for v in config.vehicles if v.id in missions]
    with LinkPool(config, open_link, clock) as pool:
        if not vehicles:
            return []
        with ThreadPoolExecutor(
            max_workers=len(vehicles), thread_name_prefix="clotho-upload"
        ) as workers:
            futures = [
                workers.submit(
                    _upload_vehicle,
                    vehicle,
                    _as_mission(vehicle, missions[vehicle.id]),
                    pool,
                    clock,
                    policy,
                    notify,
                    heartbeat_timeout_s,
                    truth_source or read_vehicle_truth,
                )
                for vehicle in vehicles
            ]
            return [future.result() for future in futures]


def _as_mission(vehicle: VehicleConfig, mission: Any) -> VehicleMission:
    if isinstance(mission, VehicleMission):
        return mission
    return VehicleMission(vehicle.id, tuple(mission), vehicle.autopilot or "ardupilot", "given")


def _upload_vehicle(
    vehicle: VehicleConfig,
    mission: VehicleMission,
    pool: LinkPool,
    clock: Clock,
    policy: RetryPolicy,
    notify: ProgressCallback,
    heartbeat_timeout_s: float | None,
    read_truth: TruthSource = read_vehicle_truth,
) -> VehicleResult:
    items = mission.items
    total = len(items)
    started = clock.monotonic()
    state = _Attempts()
    sysid: int | None = vehicle.sysid

    def finish(
        verified: bool, error: str | None, opaque_id: int = 0, incomplete: bool = False
    ) -> VehicleResult:
        if error:
            error = _strip_incomplete(strip_vehicle(error, vehicle.id), vehicle.id)
        result = VehicleResult(
            id=vehicle.id,
            items=total,
            seconds=clock.monotonic() - started,
            retries=state.protocol_retries + max(0, state.count - 1),
            verified=verified,
            error=error,
            incomplete_on_board=incomplete,
            sysid=sysid,
            attempts=state.count,
            opaque_id=opaque_id,
            connection=vehicle.connection,
            transfer_seconds=state.transfer_seconds,
            notes=state.notes,
        )
        notify(
            VehicleProgress(
                vehicle.id,
                "verified" if verified else "failed",
                total if verified else 0,
                total,
                error or "",
            )
        )
        return result

    try:
        notify(VehicleProgress(vehicle.id, "connecting", 0, total, vehicle.connection))
        link = pool.get(vehicle.connection)
        timeout = heartbeat_timeout_s or heartbeat_timeout_for(vehicle)
        peer = confirm_target(link, vehicle, timeout, clock)
        sysid = int(peer.sysid)
        rules = check_autopilot(vehicle, mission, peer)
        # the vehicle's own parameters and home first: a refusal sends nothing (no MISSION_COUNT)
        notify(VehicleProgress(vehicle.id, "checking", 0, total))
        refusals, notes = judge(
            vehicle,
            mission,
            read_truth(
                link, vehicle, peer, mission.autopilot, clock, needs=needed_settings(mission.items)
            ),
        )
        state.notes = tuple(n.message for n in notes)
        if refusals:
            raise VehicleRefused(vehicle.id, refusals)
        client = mission_client(link, vehicle, sysid, clock, rules)

        def attempt(number: int) -> Any:
            state.count = number
            state.transfer_started = clock.monotonic()
            state.count_sent = True  # upload() starts with MISSION_COUNT: the vehicle may truncate

            def on_item(done: int, _total: int = total) -> None:
                notify(VehicleProgress(vehicle.id, "uploading", done, total))

            report = client.upload(items, progress=_progress_adapter(on_item))
            state.protocol_retries += int(getattr(report, "retries", 0))
            notify(VehicleProgress(vehicle.id, "downloading", total, total))
            received = client.download()
            notify(VehicleProgress(vehicle.id, "verifying", total, total))
            differences = list(client.verify(items, received, rules))
            state.transfer_seconds = clock.monotonic() - state.transfer_started
            if differences:
                raise VerificationMismatch(vehicle.id, [str(d) for d in differences])
            return report

        def on_retry(next_attempt: int, error: BaseException, delay_s: float) -> None:
            notify(
                VehicleProgress(
                    vehicle.id,
                    "retrying",
                    0,
                    total,
                    f"attempt {next_attempt} in {delay_s:g} s after: {error}",
                )
            )

        report = policy.run(attempt, clock=clock, on_retry=on_retry)
        return finish(True, None, int(getattr(report, "opaque_id", 0) or 0))
    except UploadError as exc:
        # the client says when MISSION_COUNT may have reached the vehicle (ArduPilot truncates)
        return finish(False, str(exc), incomplete=_INCOMPLETE in str(exc))
    except VerificationMismatch as exc:
        return finish(False, str(exc), incomplete=True)
    except ClothoError as exc:  # link lost mid-transfer, bad mission for this vehicle, ...
        return finish(False, str(exc), incomplete=state.count_sent)
    except Exception as exc:  # a bug or an OS error must not take the other vehicles down
        return finish(False, f"unexpected {type(exc).__name__}: {exc}", incomplete=state.count_sent)


def check_autopilot(vehicle: VehicleConfig, mission: VehicleMission, peer: Any) -> str:
    """The read-back rules for this vehicle (ardupilot | px4 | generic), from its heartbeat.

    A vehicle whose heartbeat names ArduPilot or PX4 must get a mission made for that autopilot
    (home as item 0 or not shifts every index); vehicles that call themselves generic (MAVSDK's
    simulated vehicles, other exact stores) are compared exactly.
    """
    reported = str(getattr(peer, "autopilot_name", "generic"))
    if reported in ("ardupilot", "px4") and reported != mission.autopilot:
        raise MissionError(
            vehicle.id,
            f"its heartbeat says {reported}, but its mission ({mission.source}) was made for "
            f"{mission.autopilot}; set `autopilot: {reported}` and plan again",
        )
    return reported if reported in ("ardupilot", "px4") else "generic"


def _strip_incomplete(message: str, vehicle_id: str) -> str:
    """Drop the client's incomplete-mission sentence: the result carries it as a flag and warning."""
    return re.sub(r";\s*[^;]*" + re.escape(_INCOMPLETE), "", message)


def strip_vehicle(message: str, vehicle_id: str) -> str:
    """The message without its leading ``"<vehicle>: "`` (results are reported per vehicle)."""
    prefix = f"{vehicle_id}: "
    return message[len(prefix) :] if message.startswith(prefix) else message


def mission_client(
    link: Any, vehicle: VehicleConfig, sysid: int, clock: Clock, autopilot: str = "generic"
) -> Any:
    """A mission client for one vehicle, with the fleet file's link timeout and retries."""
    from clotho_mission.mavlink.mission_client import MissionClient

    return MissionClient(
        link,
        sysid,
        vehicle.compid,
        timeout_s=vehicle.link.timeout_s,
        retries=vehicle.link.retries,
        clock=clock.monotonic,
        vehicle_name=vehicle.id,
        autopilot=autopilot,
    )


def _progress_adapter(on_item: Callable[[int], None]) -> Callable[..., None]:
    """MissionClient reports progress as (done, total) or as an object with ``done``."""

    def callback(*args: Any, **_kwargs: Any) -> None:
        if not args:
            return
        first = args[0]
        done = getattr(first, "done", first)
        try:
            on_item(int(done))
        except (TypeError, ValueError):
            pass

    return callback
