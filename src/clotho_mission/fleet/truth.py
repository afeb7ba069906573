"""A vehicle's own truth before `upload` and `start`: its parameters and home, read and judged.

Reading goes through :mod:`clotho_mission.mavlink.params`; the rules are the pure
:mod:`clotho_mission.mission.vehicle_checks`. A vehicle that answers nothing at all while its
heartbeats are signed and this link does not sign is named as such: it ignores unsigned commands.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from clotho_mission.errors import ClothoError, LinkError, MissionError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.config import VehicleConfig
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.flight.release_model import PursuitModel
from clotho_mission.mission.items import CMD_NAV_RETURN_TO_LAUNCH, Home, MissionItem
from clotho_mission.mission.vehicle_checks import (
    TUNING_KEYS,
    Finding,
    check_vehicle,
    enough,
    parameter_names,
    specs_for,
)
from clotho_mission.safety.occupancy import ALTITUDE_BAND_M, DEFAULT_RTL_ALTITUDE_M
from clotho_mission.scenario.model import MissionSettings

#: mission.max_deviation when the plan does not say (a mission file): the scenario's default
DEFAULT_MAX_DEVIATION_M = MissionSettings().max_deviation_m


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
    needs: Sequence[str] = (),
) -> VehicleTruth:
    """Parameters (the settings ``keys`` of :mod:`~.vehicle_checks`, all by default) and home.
    ``needs``: optional settings the read waits for too (:func:`needed_settings`).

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
        enough=enough(rules, keys, needs),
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


def needed_settings(items: Sequence[MissionItem]) -> tuple[str, ...]:
    """The optional settings a mission's rules need: the RTL altitude of one that ends in RTL."""
    return ("rtl_altitude",) if any(it.command == CMD_NAV_RETURN_TO_LAUNCH for it in items) else ()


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
        # the RTL altitude the whole-flight check cleared the way home at (safety.fleet.Flight)
        planned_rtl_altitude_m=DEFAULT_RTL_ALTITUDE_M,
        rtl_band_m=ALTITUDE_BAND_M,
    )
    return [f for f in findings if f.refuse], [f for f in findings if not f.refuse]


def tuning_of(autopilot: str, params: Mapping[str, float]) -> dict[str, float]:
    """L1 period (s), damping and roll limit (deg) among what was read, by setting key."""
    from clotho_mission.mission.vehicle_checks import resolve

    rules = autopilot if autopilot in ("ardupilot", "px4") else "ardupilot"
    return {k: s.value for k, s in resolve(rules, params, TUNING_KEYS).items()}


def tuning_names(autopilot: str, key: str) -> str:
    """The names a tuning setting goes by (for messages)."""
    return " / ".join(n for s in specs_for(autopilot) if s.key == key for n, _ in s.names)


#: PursuitModel field for each tuning setting, and the `start` flag that overrides it
_MODEL_FIELDS = {
    "l1_period": ("l1_period_s", "--l1-period"),
    "l1_damping": ("l1_damping", "--l1-damping"),
    "roll_limit": ("bank_max_deg", "--roll-limit-deg"),
}


@dataclass(frozen=True)
class Tuning:
    """Where a timed release takes each vehicle's L1 tuning and roll limit from.

    ``overrides`` (by setting key: l1_period, l1_damping, roll_limit; the `start` flags) win over
    what is read from the vehicle by ``source`` (default :func:`read_vehicle_truth`).
    """

    overrides: Mapping[str, float] = field(default_factory=dict)
    source: TruthSource | None = None


def release_model(
    base: PursuitModel,
    link: Any,
    vehicle: VehicleConfig,
    peer: Any,
    mission: VehicleMission | None,
    clock: Clock,
    tuning: Tuning | None = None,
) -> PursuitModel:
    """``base`` with this vehicle's L1 period, damping and roll limit (see :class:`Tuning`).

    A setting neither read nor overridden refuses the timed release of that vehicle (MissionError).
    """
    tuning = tuning or Tuning()
    autopilot = mission.autopilot if mission is not None else "ardupilot"
    given = dict(tuning.overrides)
    values: dict[str, float] = {}
    if any(k not in given for k in _MODEL_FIELDS):
        read = tuning.source or read_vehicle_truth
        truth = read(link, vehicle, peer, autopilot, clock, TUNING_KEYS, with_home=False)
        values = tuning_of(autopilot, truth.params)
    values.update(given)
    missing = [k for k in _MODEL_FIELDS if k not in values]
    if missing:
        rules = autopilot if autopilot in ("ardupilot", "px4") else "ardupilot"
        names = ", ".join(f"{tuning_names(rules, k)} ({_MODEL_FIELDS[k][1]})" for k in missing)
        raise MissionError(
            vehicle.id,
            f"did not report {names}, which the timed release's model needs; give the flag, or "
            "`start --simultaneous`",
        )
    fields = {_MODEL_FIELDS[k][0]: float(v) for k, v in values.items() if k in _MODEL_FIELDS}
    return replace(base, **fields)
