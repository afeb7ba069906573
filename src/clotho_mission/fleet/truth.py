"""A vehicle's own truth before `upload` and `start`: its parameters and home, read and judged.

Reading goes through :mod:`clotho_mission.mavlink.params`; the rules are the pure
:mod:`clotho_mission.mission.vehicle_checks`. A vehicle that answers nothing at all while its
heartbeats are signed and this link does not sign is named as such: it ignores unsigned commands.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from clotho_mission.errors import ClothoError, LinkError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.config import VehicleConfig
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.mission.items import Home
from clotho_mission.mission.vehicle_checks import (
    Finding,
    check_vehicle,
    enough,
    parameter_names,
    specs_for,
)

#: mission.max_deviation when the plan does not say (scenario.model.MissionSettings' default)
DEFAULT_MAX_DEVIATION_M = 3.0


@dataclass(frozen=True)
class VehicleTruth:
    """What a vehicle reported: parameters by name (as the autopilot sent them) and its home."""

    params: Mapping[str, float] = field(default_factory=dict)
    home: Home | None = None


class VehicleRefused(ClothoError):
    """The vehicle would not fly its mission as planned (one or more findings that refuse)."""

    exit_status = 1
    result = "REFUSED"

    def __init__(self, vehicle: str, findings: Sequence[Finding]):
        self.vehicle = vehicle
        self.findings = tuple(findings)
        prefix = f"{vehicle}: "
        reasons = "; ".join(f.message.removeprefix(prefix) for f in self.findings)
        super().__init__(f"{vehicle}: refused before upload (nothing sent): {reasons}")


#: reads one vehicle: (link, vehicle, peer, autopilot of its mission, clock, keys) -> VehicleTruth
TruthSource = Callable[..., VehicleTruth]


def read_vehicle_truth(
    link: Any,
    vehicle: VehicleConfig,
    peer: Any,
    autopilot: str,
    clock: Clock,
    keys: Sequence[str] | None = None,
    *,
    with_home: bool = True,
) -> VehicleTruth:
    """Parameters (the settings ``keys`` of :mod:`~.vehicle_checks`, all by default) and home.

    Integer parameters are decoded as ArduPilot sends them (a cast to float) when the heartbeat
    says ArduPilot, bytewise otherwise (PX4, MAVSDK). Raises LinkError naming a signing mismatch.
    """
    from clotho_mission.mavlink.params import read_home, read_params

    sysid, compid = int(peer.sysid), int(vehicle.compid)
    rules = autopilot if autopilot in ("ardupilot", "px4") else "ardupilot"
    params = read_params(
        link,
        sysid,
        compid,
        parameter_names(rules, keys),
        timeout_s=vehicle.link.timeout_s,
        retries=vehicle.link.retries,
        bytewise=getattr(peer, "autopilot_name", "generic") != "ardupilot",
        enough=enough(rules, keys),
        clock=clock.monotonic,
    )
    if not params:
        _refuse_if_signing_mismatch(link, vehicle, peer)
    home = None
    if with_home:
        reported = read_home(
            link, sysid, compid, timeout_s=vehicle.link.timeout_s, retries=vehicle.link.retries
        )
        if reported is not None:
            home = Home(reported.lat_deg, reported.lon_deg, reported.alt_m)
    return VehicleTruth(params, home)


def _refuse_if_signing_mismatch(link: Any, vehicle: VehicleConfig, peer: Any) -> None:
    if getattr(peer, "signed", False) and not getattr(link, "signs_outgoing", True):
        raise LinkError(
            f"{vehicle.id}: its messages are signed (MAVLink 2 signing is on) but this link does "
            f"not sign, and it answered no request: it ignores unsigned commands; add "
            "`signing: {key_file: ...}` with its key to the fleet file"
        )


def judge(
    vehicle: VehicleConfig, mission: VehicleMission, truth: VehicleTruth
) -> tuple[list[Finding], list[Finding]]:
    """(refusals, notes) for this vehicle's mission and what it reported."""
    findings = check_vehicle(
        vehicle.id,
        mission.autopilot,
        mission.items,
        mission.planned_home,
        truth.params,
        truth.home,
        max_deviation_m=mission.max_deviation_m or DEFAULT_MAX_DEVIATION_M,
    )
    return [f for f in findings if f.refuse], [f for f in findings if not f.refuse]


def tuning_of(autopilot: str, params: Mapping[str, float]) -> dict[str, float]:
    """L1 period (s), damping and roll limit (deg) among what was read, by setting key."""
    from clotho_mission.mission.vehicle_checks import TUNING_KEYS, resolve

    rules = autopilot if autopilot in ("ardupilot", "px4") else "ardupilot"
    return {k: s.value for k, s in resolve(rules, params, TUNING_KEYS).items()}


def tuning_names(autopilot: str, key: str) -> str:
    """The names a tuning setting goes by (for messages)."""
    return " / ".join(n for s in specs_for(autopilot) if s.key == key for n, _ in s.names)
