"""``clotho-mission signing setup --fleet fleet.yaml``: give the fleet's signing key to its vehicles.

The key (``signing: {key_file: ...}`` in the fleet file, 32 bytes) travels in clear text inside
SETUP_SIGNING, so run this only over links you trust (USB, a wired bench link). It is the only
command that ever sends the key; ``upload`` and ``start`` merely sign with it. Per vehicle it
reports whether the key was sent and whether the vehicle then answered with signed messages.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from clotho_mission.cli.upload_cmd import add_fleet_arguments
from clotho_mission.errors import ClothoError, FleetFileError
from clotho_mission.fleet.clock import Clock, SystemClock

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table

# pymavlink's links are imported when the command runs (see upload_cmd)
if TYPE_CHECKING:
    from clotho_mission.fleet.config import FleetConfig, VehicleConfig

#: MAVLink 2 signing timestamps count 10 us units from 2015-01-01T00:00:00Z
SIGNING_EPOCH_S = 1420070400


@dataclass(frozen=True)
class SigningStatus:
    id: str
    sysid: int | None
    key_sent: bool
    signed_reply: bool
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "sysid": self.sysid,
            "key_sent": self.key_sent,
            "signed_reply": self.signed_reply,
            "error": self.error,
        }


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "signing",
        help="MAVLink 2 signing: send the fleet's key to its vehicles (`signing setup`)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = parser.add_subparsers(dest="signing_action", metavar="ACTION", required=True)
    setup = actions.add_parser(
        "setup", help="send SETUP_SIGNING with the fleet file's key to every vehicle"
    )
    add_fleet_arguments(setup)
    setup.add_argument(
        "--reply-timeout",
        type=float,
        default=3.0,
        metavar="S",
        help="how long to wait for a signed message from each vehicle after the key (default 3 s)",
    )
    setup.set_defaults(func=run)


def signing_timestamp(now_s: float) -> int:
    """The MAVLink 2 signing timestamp for Unix time ``now_s`` (10 us units since 2015)."""
    return int((now_s - SIGNING_EPOCH_S) * 100_000)


def setup_signing(
    config: FleetConfig, *, reply_timeout_s: float = 3.0, clock: Clock | None = None
) -> list[SigningStatus]:
    """Send the key to every vehicle in parallel; report who then signs its messages."""
    from clotho_mission.fleet.links import LinkPool, confirm_target
    from clotho_mission.fleet.runner import heartbeat_timeout_for

    if config.signing is None:
        raise FleetFileError.single(
            str(config.source), "signing", "no `signing: {key_file: ...}` in the fleet file"
        )
    clock = clock or SystemClock()
    key = config.signing.key
    # Sign our own messages with the new key but accept unsigned replies: vehicles that have no
    # key yet answer unsigned, and that is exactly the state this command changes.
    setup_config = _with_unsigned_allowed(config)

    with LinkPool(setup_config, clock=clock) as pool:

        def one(vehicle: VehicleConfig) -> SigningStatus:
            sysid = vehicle.sysid
            try:
                link = pool.get(vehicle.connection)
                sysid = int(
                    confirm_target(link, vehicle, heartbeat_timeout_for(vehicle), clock).sysid
                )
                link.send_setup_signing(sysid, vehicle.compid, key, signing_timestamp(clock.time()))
            except ClothoError as exc:
                return SigningStatus(vehicle.id, sysid, False, False, _strip(str(exc), vehicle.id))
            link.drain(source_system=sysid, source_component=vehicle.compid)
            signed = link.recv(
                ["HEARTBEAT"],
                source_system=sysid,
                source_component=vehicle.compid,
                timeout_s=reply_timeout_s,
                condition=lambda msg: bool(getattr(msg, "_signed", False)),
            )
            note = None if signed else "key sent, but no signed message came back (no signing?)"
            return SigningStatus(vehicle.id, sysid, True, signed is not None, note)

        with ThreadPoolExecutor(max_workers=max(1, len(config.vehicles))) as workers:
            return list(workers.map(one, config.vehicles))


def _with_unsigned_allowed(config: FleetConfig) -> FleetConfig:
    from dataclasses import replace

    assert config.signing is not None
    return replace(config, signing=replace(config.signing, allow_unsigned=True))


def _strip(message: str, vehicle_id: str) -> str:
    prefix = f"{vehicle_id}: "
    return message[len(prefix) :] if message.startswith(prefix) else message


def run(args: argparse.Namespace) -> int:
    from clotho_mission.fleet.config import load_fleet

    config = load_fleet(args.fleet)
    started = time.monotonic()
    statuses = setup_signing(config, reply_timeout_s=args.reply_timeout)
    if args.json:
        print(json.dumps({"vehicles": [s.to_dict() for s in statuses]}, indent=2))
    else:
        table = Table(title=f"signing setup ({time.monotonic() - started:.1f} s)")
        for column in ("vehicle", "sysid", "key sent", "signed reply", "note"):
            table.add_column(column)
        for s in statuses:
            table.add_row(
                s.id,
                "" if s.sysid is None else str(s.sysid),
                "[green]yes[/green]" if s.key_sent else "[red]NO[/red]",
                "yes" if s.signed_reply else "no",
                s.error or "",
            )
        Console(width=max(100, Console().width)).print(table)
    return 0 if statuses and all(s.key_sent for s in statuses) else 1
