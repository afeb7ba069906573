"""The winds a timed release may be predicted in (pure): a WIND message's, and the plan's scenario
wind at each vehicle's altitude (:func:`clotho_mission.fleet.release_core.hold_wind` chooses)."""

from __future__ import annotations

from collections.abc import Mapping

from clotho_mission.scenario.model import WindBand

__all__ = ["wind_vector", "winds_from_echo"]


def wind_vector(speed_ms: float, from_deg: float) -> tuple[float, float]:
    """The air's (east, north) velocity for a wind blowing FROM ``from_deg`` (compass): the
    scenario's own convention (:attr:`clotho_mission.scenario.model.WindBand.vector_ms`)."""
    return WindBand(speed_ms, from_deg).vector_ms


def winds_from_echo(
    echo: Mapping[str, object], altitudes_m: Mapping[str, float]
) -> dict[str, tuple[float, float]]:
    """Each vehicle's wind (east, north) at its altitude from a plan's echoed scenario ``wind``
    (a list of bands ``{speed, from_deg, below_m?}``, lowest first; absent: none)."""
    bands = echo.get("wind")
    if not isinstance(bands, list) or not bands:
        return {}
    out = {}
    for vehicle, alt in altitudes_m.items():
        band = next(
            (b for b in bands if b.get("below_m") is None or alt < float(b["below_m"])), bands[-1]
        )
        out[vehicle] = wind_vector(float(band["speed"]), float(band["from_deg"]))
    return out
