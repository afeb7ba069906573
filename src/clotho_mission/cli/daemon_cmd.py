"""``clotho-mission daemon --config daemon.yaml``: the companion-computer service beside one autopilot.

It takes up a plan from its inbox folder or ``POST /plan``, uploads it with the verified client,
waits for ``POST /start {"t0_utc": ...}`` (refused unless the vehicle's GPS time and the host
clock agree), releases the vehicle from its hold so that it passes A at T0, watches its progress
and keeps time (``time_keeping.enabled``: DO_CHANGE_SPEED to hold its schedule, from the release
to B), serves ``GET /status`` and ``POST /abort``, and logs every command it sends as JSONL. It never arms and never changes mode; the release and an
abort are jumps in the mission (DO_SET_MISSION_CURRENT). State persists; a restart resumes.
See README "Deploying the daemon".
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "daemon",
        help="companion-computer service beside one autopilot (inbox, HTTP API, release, time-keeping)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", required=True, metavar="DAEMON.yaml", help="the daemon file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # imported here, when the command runs: `clotho-mission --help` stays fast
    from clotho_mission.cli.start_cmd import airspeed_range
    from clotho_mission.daemon.api import ApiServer
    from clotho_mission.daemon.config import load_daemon_config
    from clotho_mission.daemon.inbox import Inbox
    from clotho_mission.daemon.service import Daemon
    from clotho_mission.daemon.store import CommandLog
    from clotho_mission.daemon.vehicle import MavlinkVehicle
    from clotho_mission.fleet.clock import SystemClock, VehicleClock
    from clotho_mission.fleet.keeper import keeper_factory

    config = load_daemon_config(args.config)
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stderr
    )
    log = logging.getLogger("clotho_mission.daemon")
    if config.api.token_file.stat().st_mode & 0o077:
        log.warning("WARNING: %s is readable by others: chmod 600 it", config.api.token_file)
    clock: Any = SystemClock()
    if config.time_scale != 1.0:
        clock = VehicleClock(config.time_scale)
    vehicle = MavlinkVehicle(config, CommandLog(config.log), clock)
    if isinstance(clock, VehicleClock):
        anchor_on_vehicle(vehicle, clock, log)

    # time_keeping.enabled: the schedule keeper (control.keeper) on the accepted plan, inside the
    # vehicle's own airspeed range; the daemon calls the factory only when it is enabled
    # (otherwise the mission's own speeds are flown)
    def current_plan() -> dict[str, Any] | None:
        return daemon.plan.document if daemon.plan is not None else None

    def make_keeper(vehicle_plan: Any, t0_utc_s: float) -> Any:
        # the vehicle's own commandable range (ArduPlane AIRSPEED_MIN/MAX), as `start
        # --keep-time` reads it: a DO_CHANGE_SPEED outside it is ignored, and the shared clock
        # must count on the floor the vehicle will fly, not on the plan's
        v = config.vehicle
        link = (vehicle.link(), int(v.sysid or 1), v.compid)
        own = airspeed_range(link, vehicle_plan.mission.autopilot, v, clock)
        return keeper_factory(current_plan, airspeed_range=own)(vehicle_plan, t0_utc_s)

    daemon = Daemon(config, vehicle, clock, keeper_factory=make_keeper)
    status = daemon.resume()
    log.info("%s: %s (state %s)", config.vehicle.id, config.vehicle.connection, status.state.value)
    inbox = Inbox(config.inbox)

    def stop(_signum: int, _frame: Any) -> None:
        daemon.stop()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    with ApiServer(daemon, config.api.bind, config.api.port, config.api.token) as server:
        log.info("API listening on %s:%d; inbox %s", *server.address, config.inbox)
        try:
            daemon.run(inbox)
        finally:
            vehicle.close()
    return 0


def anchor_on_vehicle(
    vehicle: Any, clock: Any, log: logging.Logger, samples: int = 5, tries: int = 20
) -> None:
    """Beside a simulator (``clock.time_scale`` != 1) the daemon keeps the vehicle's time: its
    clock starts from the vehicle's GPS time (SYSTEM_TIME). Each reading arrives late by the
    link's and the host's delay, scaled by the time scale, so of ``samples`` readings the least
    late one (the largest GPS time less the scaled host time at reading) anchors the clock.
    Without any, the daemon cannot know the vehicle's time: it stops with that reason."""
    from clotho_mission.errors import ClothoError, LinkError

    best: tuple[float, float] | None = None
    got_count = 0
    for _ in range(tries):
        try:
            got = vehicle.gps_time()
        except ClothoError:
            got = None
        if got is None:
            continue
        at = clock.monotonic()
        if best is None or got[0] - clock.scale * at > best[0] - clock.scale * best[1]:
            best = (got[0], at)
        got_count += 1
        if got_count >= samples:
            break
    if best is None:
        raise LinkError(
            f"{vehicle.vehicle.id}: no GPS time (SYSTEM_TIME) to keep the vehicle's time"
        )
    clock.anchor(*best)
    log.warning(
        "time_scale %g: keeping the vehicle's time (GPS time from SYSTEM_TIME, x%g the host "
        "clock): for simulators only",
        clock.scale,
        clock.scale,
    )
