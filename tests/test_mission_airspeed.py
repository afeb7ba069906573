"""The airspeed conventions against the published ISA table (ICAO Doc 7488, geopotential
altitude), typed here from the standard rather than computed by the code under test."""

from __future__ import annotations

import math

import pytest

from clotho_mission.mission.airspeed import (
    commanded_airspeed_ms,
    density_kgm3,
    density_ratio,
    eas_to_tas,
    eas_to_tas_factor,
    isa_pressure_pa,
    isa_temperature_k,
    tas_to_eas,
    true_airspeed_ms,
)

#: ISA table: altitude m -> (temperature K, pressure Pa, density kg/m^3)
ISA_TABLE = {
    0.0: (288.15, 101325.0, 1.2250),
    1000.0: (281.65, 89875.0, 1.1117),
    1500.0: (278.40, 84556.0, 1.0581),
    3000.0: (268.65, 70109.0, 0.9091),
}


@pytest.mark.parametrize("alt", sorted(ISA_TABLE))
def test_atmosphere_matches_the_isa_table(alt):
    t_k, p_pa, rho = ISA_TABLE[alt]
    assert isa_temperature_k(alt) == pytest.approx(t_k, abs=0.01)
    assert isa_pressure_pa(alt) == pytest.approx(p_pa, abs=2.0)
    assert density_kgm3(alt) == pytest.approx(rho, abs=1.5e-4)


def test_sea_level_eas_is_tas():
    assert tas_to_eas(20.0, 0.0) == pytest.approx(20.0, abs=1e-6)
    assert commanded_airspeed_ms(20.0, "ardupilot", 0.0) == pytest.approx(20.0, abs=1e-6)
    assert commanded_airspeed_ms(20.0, "px4", 0.0) == pytest.approx(20.0, abs=1e-6)


def test_at_1500_m_ardupilot_is_commanded_equivalent_airspeed():
    # from the table: EAS = TAS sqrt(rho / rho0) = 20 * sqrt(1.0581 / 1.2250) = 18.588
    expected = 20.0 * math.sqrt(1.0581 / 1.2250)
    assert commanded_airspeed_ms(20.0, "ardupilot", 1500.0) == pytest.approx(expected, abs=0.005)
    # and the other way round: ArduPlane flies that demand as 20 m/s true
    assert true_airspeed_ms(expected, "ardupilot", 1500.0) == pytest.approx(20.0, abs=0.005)
    # sending the true airspeed instead would fly 7.6 % fast
    assert eas_to_tas(20.0, 1500.0) / 20.0 == pytest.approx(math.sqrt(1.2250 / 1.0581), abs=2e-4)


def test_px4_calibrated_airspeed_is_taken_as_equivalent():
    assert commanded_airspeed_ms(20.0, "px4", 1500.0) == pytest.approx(
        20.0 * math.sqrt(1.0581 / 1.2250), abs=0.005
    )


def test_a_warm_site_lowers_the_density():
    # 35 degC at a 1500 m site is ISA + 29.85 K: rho = p / (R T) with the table's pressure
    rho = 84556.0 / (287.05287 * (35.0 + 273.15))
    got = commanded_airspeed_ms(20.0, "ardupilot", 1500.0, temperature_c=35.0)
    assert got == pytest.approx(20.0 * math.sqrt(rho / 1.2250), abs=0.005)
    # the temperature is measured at the site; 100 m above it the same offset applies
    above = commanded_airspeed_ms(
        20.0, "ardupilot", 1600.0, temperature_c=35.0, temperature_alt_amsl_m=1500.0
    )
    assert above < got


def test_eas_to_tas_factor_is_ardupilots_eas2tas():
    assert eas_to_tas_factor(0.0) == pytest.approx(1.0)
    assert eas_to_tas_factor(3000.0) == pytest.approx(math.sqrt(1.2250 / 0.9091), abs=2e-4)
    assert density_ratio(3000.0) == pytest.approx(0.9091 / 1.2250, abs=2e-4)


def test_unknown_autopilot_and_altitudes_out_of_the_troposphere_are_refused():
    with pytest.raises(ValueError, match="autopilot"):
        commanded_airspeed_ms(20.0, "inav", 100.0)
    with pytest.raises(ValueError, match="troposphere"):
        commanded_airspeed_ms(20.0, "ardupilot", 12000.0)


# -- missions: what DO_CHANGE_SPEED carries, and what the as-commanded check reads back ----------
def _straight_mission(origin_alt_m: float, autopilot: str, temperature_c: float | None = None):
    from clotho_mission.geo.frame import EnuFrame
    from clotho_mission.geometry.path import Path
    from clotho_mission.geometry.segments import Segment
    from clotho_mission.mission import build_mission
    from clotho_mission.scenario.model import (
        AccelLimits,
        Aircraft,
        MissionSettings,
        Origin,
        SpeedLimits,
    )
    from clotho_mission.timing.trajectory import constant_speed

    frame = EnuFrame(Origin(41.1155, 14.1781, origin_alt_m))
    path = Path.from_segments([Segment.line(0.0, 0.0, 0.0, 2000.0)])
    aircraft = Aircraft(
        1 / 260, 1e-4, 260.0, 30.0, 10.0, SpeedLimits(12.0, 25.0, 18.0), AccelLimits(-0.35, 0.9)
    )
    mission = build_mission(
        "uav1",
        path,
        constant_speed(path.length_m, 20.0),
        100.0,
        MissionSettings(autopilot=autopilot),
        frame,
        [],
        aircraft,
        site_temperature_c=temperature_c,
    )
    return frame, mission


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
@pytest.mark.parametrize(
    ("origin_alt_m", "rho_route"),
    [(-100.0, 1.2250), (1400.0, 1.0581)],  # the route flies 100 m above home: 0 m / 1500 m AMSL
)
def test_mission_commands_the_autopilots_airspeed_at_the_site(autopilot, origin_alt_m, rho_route):
    from clotho_mission.mission.as_flown import as_commanded_trajectory
    from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED

    frame, mission = _straight_mission(origin_alt_m, autopilot)
    speeds = [i.param2 for i in mission.items if i.command == CMD_DO_CHANGE_SPEED]
    # a planned 20 m/s true airspeed; at 1500 m AMSL ArduPlane must get ~18.59 m/s EAS (sending
    # 20 would fly 7.6 % fast), PX4 the same as CAS
    assert speeds == [pytest.approx(20.0 * math.sqrt(rho_route / 1.2250), abs=0.006)]
    # read back in the same convention, the commanded flight takes the planned 100 s
    track = as_commanded_trajectory(mission.items, frame, autopilot=autopilot)
    assert track.t_s[-1] == pytest.approx(2000.0 / 20.0, abs=0.05)


def test_mission_at_a_hot_site_commands_less_equivalent_airspeed():
    from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED

    _, mission = _straight_mission(1400.0, "ardupilot", temperature_c=35.0)
    (speed,) = [i.param2 for i in mission.items if i.command == CMD_DO_CHANGE_SPEED]
    # 35 degC measured at the 1400 m home: ISA + 29.6 K; at the route (1500 m, table p 84556 Pa)
    t_route = 35.0 + 273.15 - 0.0065 * 100.0
    rho = 84556.0 / (287.05287 * t_route)
    assert speed == pytest.approx(20.0 * math.sqrt(rho / 1.2250), abs=0.006)
