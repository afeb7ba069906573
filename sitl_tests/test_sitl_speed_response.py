"""ArduPlane's airspeed response to DO_CHANGE_SPEED steps, measured in SITL against the model.

One aircraft takes off to 100 m above its home (150 m AMSL) and flies a 15 km straight leg in
still air. On it, DO_CHANGE_SPEED (airspeed) steps it 18 -> 24 -> 14 -> 22 -> 18 m/s, each held
for ``STEP_WINDOW_S`` of sim time. The steps go as COMMAND_LONG in AUTO: ArduPlane's handler calls
the same ``do_change_speed`` as a mission item (ArduPlane/GCS_MAVLink_Plane.cpp,
commands_logic.cpp). Speeds recorded at 20 Hz of sim time on SERIAL2: VFR_HUD.airspeed (the
airspeed estimate, EAS; tagged with the sim time of the GLOBAL_POSITION_INT before it) and the
ground velocity of GLOBAL_POSITION_INT (in still air the true airspeed).

For every step the figures of sitl_tests/speed_steps.py are compared with the prediction of
``clotho_mission.mission.tecs_loop.fly_speed_schedule``: ArduPlane's TECS and pitch controller
ported from the source, flying SIM_Plane's airframe, with plane.parm's values and nothing fitted
(no figure of this flight goes into it; TECS's speed-trim integrator starts at its upper limit,
where an earlier flight's log had it after the climb-out), fed the same speed steps at the same
sim times. The
prediction of the rate-limit model the as-commanded check uses
(``speed_response.arduplane_tecs_response``: TECS's demand ramp and the lag ARDUPLANE_SITL_LAG_S
measured in an earlier flight) is reported beside it. The goal: the time to reach the new speed
(within 0.5 m/s) predicted within ``REACH_TOLERANCE_S``.
Figures are printed, and written as speed_response.json into ARDUPILOT_SITL_REPORT when set.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from clotho_mission.mavlink.link import mavlink
from clotho_mission.mavlink.mission_client import MissionClient
from clotho_mission.mission.items import (
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    Home,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.mission.speed_response import TecsSpeedLimits, arduplane_tecs_response
from clotho_mission.mission.tecs_loop import fly_speed_schedule, reach_time_s
from sitl_harness import (
    MSG_GLOBAL_POSITION_INT,
    MSG_MISSION_CURRENT,
    PLANE_MODE_AUTO,
    HomeLocation,
    PositionRecorder,
    SitlError,
    SitlInstance,
    mission_current,
    sitl_fleet,
    speedup,
)
from speed_steps import step_figures

HOME = HomeLocation(41.1155, 14.1781, 50.0, 90.0)
ALT_M = 100.0
LEG_M = 15_000.0
#: the first speed is where the aircraft settles before the first step
SPEEDS_MS = (18.0, 24.0, 14.0, 22.0, 18.0)
SETTLE_S = 30.0
STEP_WINDOW_S = 35.0
#: the goal: the model predicts when the aircraft reaches the new speed to within this
REACH_TOLERANCE_S = 1.0
BAND_MS = 0.5
RECORD_HZ = 20.0
WALL_LIMIT_S = 900.0
DEG_PER_M = 1.0 / 111_320.0


def isa_eas2tas(alt_amsl_m: float) -> float:
    """sqrt(rho0 / rho) of the ISA troposphere (AP_Baro uses the same atmosphere)."""
    t0, lapse, g, r = 288.15, 0.0065, 9.80665, 287.05287
    theta = (t0 - lapse * alt_amsl_m) / t0
    return float(math.sqrt(theta ** -(g / (lapse * r) - 1.0)))


def _mission() -> tuple[MissionItem, ...]:
    """Home, takeoff to ALT_M, one waypoint LEG_M along the home heading (east)."""
    east = LEG_M * DEG_PER_M / math.cos(math.radians(HOME.lat_deg))
    lat, lon = deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg)
    frame = FRAME_GLOBAL_RELATIVE_ALT_INT
    return (
        Home(HOME.lat_deg, HOME.lon_deg, HOME.alt_m).as_item(),
        MissionItem(
            seq=1, frame=frame, command=CMD_NAV_TAKEOFF, param1=12.0, x=lat, y=lon, z=ALT_M
        ),
        MissionItem(
            seq=2,
            frame=frame,
            command=CMD_NAV_WAYPOINT,
            x=lat,
            y=deg_to_e7(HOME.lon_deg + east),
            z=ALT_M,
        ),
    )


def _arrays(recorder: PositionRecorder) -> tuple[np.ndarray, np.ndarray]:
    """GLOBAL_POSITION_INT rows (wall, sim, ground speed, rel alt, vz) and VFR_HUD rows (sim,
    airspeed, throttle) of the recording."""
    t = recorder.snapshot()
    gpi = np.column_stack([t.wall_s, t.sim_s, t.speed_ms, t.alt_rel_m, t.vz_ms])
    return gpi.astype(float), np.asarray(t.hud, dtype=float).reshape(-1, 3)


def _wait_sim(recorder: PositionRecorder, sim_s: float, timeout_s: float = WALL_LIMIT_S) -> None:
    """Until the sim clock has advanced ``sim_s`` from now."""
    start = recorder.latest()
    if start is None:
        raise SitlError("no samples")
    deadline = time.monotonic() + timeout_s
    while (latest := recorder.latest()) is not None and latest[0] < start[0] + sim_s:
        if time.monotonic() > deadline:
            raise SitlError(f"the sim did not advance {sim_s} s in {timeout_s} s wall")
        time.sleep(0.05)


def _wait_on_leg(plane: SitlInstance, recorder: PositionRecorder) -> None:
    """Until the straight leg is the current item and the aircraft is level at ALT_M."""
    assert plane.control is not None
    deadline = time.monotonic() + WALL_LIMIT_S
    while time.monotonic() < deadline:
        seq = mission_current(plane.control, plane.sysid, 0.1)
        latest = recorder.latest()
        if seq == 2 and latest is not None and abs(latest[3] - ALT_M) < 3.0:
            return
        time.sleep(0.1)
    raise SitlError("the aircraft never reached its leg at altitude")


def _command_speed(plane: SitlInstance, recorder: PositionRecorder, speed_ms: float) -> float:
    """DO_CHANGE_SPEED (airspeed); returns the sim time of the command (mid send..ack)."""
    sent = time.time()
    result = plane.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, (0.0, speed_ms, -1.0))
    acked = time.time()
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise SitlError(f"DO_CHANGE_SPEED {speed_ms} m/s: result {result}")
    time.sleep(0.2)  # let a sample after the ack arrive before interpolating
    return recorder.snapshot().sim_at_wall(0.5 * (sent + acked))


@pytest.fixture(scope="module")
def flight(arduplane: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Fly the steps once; yields the recorded signals and command times."""
    with sitl_fleet(arduplane, [HOME], tmp_path_factory.mktemp("sitl-speed"), 11) as fleet:
        plane = fleet[0]
        assert plane.control is not None
        MissionClient(
            plane.control, plane.sysid, 1, vehicle_name="sitl-speed", autopilot="ardupilot"
        ).upload_verified(_mission())
        link = plane.open_extra(2)
        plane.set_message_interval(MSG_GLOBAL_POSITION_INT, RECORD_HZ, link=link)
        plane.set_message_interval(mavlink.MAVLINK_MSG_ID_VFR_HUD, RECORD_HZ, link=link)
        plane.set_message_interval(MSG_MISSION_CURRENT, 2.0)
        recorder = PositionRecorder(link, plane.sysid, hud=True).start()
        try:
            plane.set_mode(PLANE_MODE_AUTO)
            plane.arm()
            _wait_on_leg(plane, recorder)
            wall0 = time.time()
            commands = [_command_speed(plane, recorder, SPEEDS_MS[0])]
            _wait_sim(recorder, SETTLE_S)
            for speed in SPEEDS_MS[1:]:
                commands.append(_command_speed(plane, recorder, speed))
                _wait_sim(recorder, STEP_WINDOW_S)
            wall1 = time.time()
        finally:
            recorder.stop()
        gpi, hud = _arrays(recorder)
    track = recorder.snapshot()
    sim_rate = (track.sim_at_wall(wall1) - track.sim_at_wall(wall0)) / (wall1 - wall0)
    yield {"gpi": gpi, "hud": hud, "commands": commands, "sim_rate": sim_rate}


def _analyse(flight: dict[str, Any]) -> dict[str, Any]:
    gpi, hud, commands = flight["gpi"], flight["hud"], flight["commands"]
    eas2tas = isa_eas2tas(HOME.alt_m + ALT_M)
    # the closed loop flies the same commands at the same sim times (from the first one on)
    schedule = [(t - commands[0], v) for t, v in zip(commands, SPEEDS_MS, strict=True)]
    loop_t, _, loop_eas = fly_speed_schedule(
        schedule, schedule[-1][0] + STEP_WINDOW_S, HOME.alt_m + ALT_M
    )
    loop_t = loop_t + commands[0]
    steps = []
    for k in range(1, len(SPEEDS_MS)):
        v0, v1, t_cmd = SPEEDS_MS[k - 1], SPEEDS_MS[k], commands[k]
        end = t_cmd + STEP_WINDOW_S
        h = hud[(hud[:, 0] >= t_cmd - 2.0) & (hud[:, 0] < end)].copy()
        g = gpi[(gpi[:, 1] >= t_cmd - 2.0) & (gpi[:, 1] < end)]
        before_h, before_g = h[h[:, 0] < t_cmd], g[g[:, 1] < t_cmd]
        eas = step_figures(h[:, 0] - t_cmd, h[:, 1], v0, v1, band_ms=BAND_MS)
        tas = step_figures(g[:, 1] - t_cmd, g[:, 2], v0 * eas2tas, v1 * eas2tas, band_ms=BAND_MS)
        model = arduplane_tecs_response(v0, v1, TecsSpeedLimits(), eas2tas=eas2tas)
        in_step = (loop_t >= t_cmd) & (loop_t < end)
        loop = step_figures(loop_t[in_step] - t_cmd, loop_eas[in_step], v0, v1, band_ms=BAND_MS)
        ramp_only = arduplane_tecs_response(v0, v1, TecsSpeedLimits(), lag_s=0.0, eas2tas=eas2tas)
        dt = 1.0 / RECORD_HZ
        inside = (h[:, 0] >= t_cmd) & (h[:, 0] < t_cmd + 25.0)
        t_in, v_in = h[inside, 0] - t_cmd, h[inside, 1]
        limits = TecsSpeedLimits()
        source_rate = (
            limits.accel_up_ms2(v0 * eas2tas)
            if v1 > v0
            else -limits.accel_down_ms2(v0 * eas2tas, eas2tas)
        )
        steps.append(
            {
                "from_ms": v0,
                "to_ms": v1,
                "eas_before_mean_ms": float(before_h[:, 1].mean()),
                "tas_before_mean_ms": float(before_g[:, 2].mean()),
                "eas": eas.to_dict(),
                "tas": tas.to_dict(),
                "altitude_range_m": [float(g[:, 3].min()), float(g[:, 3].max())],
                "throttle_range_pct": [float(h[:, 2].min()), float(h[:, 2].max())],
                "predicted": {
                    "ramp_s": model.ramp_s(v0, v1),
                    "mean_rate_ms2": (v1 - v0) / model.ramp_s(v0, v1),
                    "rate_at_start_tas_ms2": source_rate,
                    "reach_s": model.time_to_reach_s(v0, v1, BAND_MS),
                    "t10_s": model.time_to_fraction_s(v0, v1, 0.1),
                    "t90_s": model.time_to_fraction_s(v0, v1, 0.9),
                    "delay_s": model.delay_s,
                },
                "closed_loop": loop.to_dict(),
                "reach_error_s": eas.reach_s - reach_time_s(loop_t, loop_eas, t_cmd, v1, BAND_MS),
                "lag_model_reach_error_s": eas.reach_s - model.time_to_reach_s(v0, v1, BAND_MS),
                "ramp_only_reach_s": ramp_only.time_to_reach_s(v0, v1, BAND_MS),
                # distance flown in the 25 s after the command, model minus measured (EAS)
                "distance_model_minus_flown_m": float(
                    np.sum(model.speed_at(t_in, v0, v1) - v_in) * dt
                ),
                "distance_ramp_only_minus_flown_m": float(
                    np.sum(ramp_only.speed_at(t_in, v0, v1) - v_in) * dt
                ),
                # the recorded step, 10 Hz: [t since the command, EAS]
                "eas_samples": [
                    [round(float(a - t_cmd), 2), round(float(b), 3)] for a, b in h[::2, :2]
                ],
            }
        )
    settled = []
    for k, t_cmd in enumerate(flight["commands"]):
        lo, hi = t_cmd + STEP_WINDOW_S - 10.0, t_cmd + (SETTLE_S if k == 0 else STEP_WINDOW_S)
        h = hud[(hud[:, 0] >= lo) & (hud[:, 0] < hi)]
        g = gpi[(gpi[:, 1] >= lo) & (gpi[:, 1] < hi)]
        if len(h) and len(g):
            settled.append(float(g[:, 2].mean() / h[:, 1].mean()))
    return {
        "speedup": speedup(),
        "sim_rate": flight["sim_rate"],
        "altitude_m": ALT_M,
        "altitude_amsl_m": HOME.alt_m + ALT_M,
        "isa_eas2tas": eas2tas,
        "measured_tas_over_eas": settled,
        "record_hz": RECORD_HZ,
        "steps": steps,
    }


def _print(report: dict[str, Any]) -> None:
    print(
        f"\nSITL speed steps at {report['altitude_amsl_m']:.0f} m AMSL, speedup x{report['speedup']}"
        f" (sim rate x{report['sim_rate']:.2f}); TAS/EAS measured "
        f"{[round(x, 4) for x in report['measured_tas_over_eas']]}, ISA {report['isa_eas2tas']:.4f}"
    )
    for s in report["steps"]:
        e, p = s["eas"], s["predicted"]
        print(
            f"  {s['from_ms']:.0f}->{s['to_ms']:.0f}: first {e['first_response_s']:.2f} s, "
            f"dead {e['dead_time_s']:.2f} s, t10 {e['t10_s']:.2f} / t90 {e['t90_s']:.2f} s "
            f"(pred {p['t10_s']:.2f} / {p['t90_s']:.2f}), rise {e['rise_s']:.2f} s, "
            f"peak accel EAS {e['peak_accel_ms2']:+.2f} / TAS {s['tas']['peak_accel_ms2']:+.2f} "
            f"m/s2 (TECS limit at start {p['rate_at_start_tas_ms2']:+.2f}, mean "
            f"{p['mean_rate_ms2']:+.2f}), overshoot {e['overshoot_ms']:.2f} m/s, reach "
            f"{e['reach_s']:.2f} s (closed loop {s['closed_loop']['reach_s']:.2f}, overshoot "
            f"{s['closed_loop']['overshoot_ms']:.2f}; lag model {p['reach_s']:.2f}, ramp only "
            f"{s['ramp_only_reach_s']:.2f}), "
            f"distance model-flown {s['distance_model_minus_flown_m']:+.1f} m (ramp only "
            f"{s['distance_ramp_only_minus_flown_m']:+.1f}), settle {e['settle_s']:.2f} s, "
            f"alt {s['altitude_range_m'][0]:.1f}..{s['altitude_range_m'][1]:.1f} m"
        )
    target = os.environ.get("ARDUPILOT_SITL_REPORT")
    if target:
        folder = Path(target)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "speed_response.json").write_text(
            json.dumps(report, indent=2) + "\n", encoding="utf-8"
        )


@pytest.fixture(scope="module")
def report(flight: dict[str, Any]) -> dict[str, Any]:
    analysed = _analyse(flight)
    _print(analysed)
    return analysed


STEP_CASES = [
    pytest.param(1, id="18-24"),
    pytest.param(2, id="24-14"),
    pytest.param(3, id="14-22"),
    pytest.param(4, id="22-18"),
]


@pytest.mark.parametrize("step", STEP_CASES)
def test_speed_step_reaches_the_new_speed_when_the_model_predicts(
    report: dict[str, Any], step: int
) -> None:
    s = report["steps"][step - 1]
    assert not math.isnan(s["eas"]["settle_s"]), ("never settled", s)
    assert abs(s["reach_error_s"]) <= REACH_TOLERANCE_S, s
