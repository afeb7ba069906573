"""How much of each aircraft's speed band the schedule leaves the time-keeper (pure).

``deconfliction.speed_headroom_ms`` set in the scenario is used as given. Unset, it is chosen:

- in still air 0, the whole band, as the paper (the time-keeper meets its goals there: see the
  README's SITL figures);
- in a wind the scenario gives, :data:`AUTO_HEADROOMS_MS` in turn, the first that the fleet
  can be deconflicted with. In a wind the deconfliction often slows an aircraft to the band's
  floor for long stretches (on a heading where the floor airspeed already makes good the
  band's lowest ground speed), and there the keeper cannot take back a lead. On the 10-aircraft
  corridor in 10 m/s from 0 (simulated, exact wind, shared clock) the arrivals came 1.8-3.1 s
  early with 0, 0.7-1.7 s with 0.5 and -0.8..+0.7 s with 1 m/s kept; from 270 the same corridor
  has no plan with 1 m/s (its tailwind band is narrow), so it falls back.

The headroom used is in the fleet plan's deconfliction settings and in the timing report.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

from clotho_mission.errors import DeconflictionError
from clotho_mission.scenario.model import DeconflictionSettings, SpeedLimits
from clotho_mission.timing.deconflict import FleetTiming, headroom_band

#: tried in turn in a wind when the scenario does not set the headroom (m/s of ground speed)
AUTO_HEADROOMS_MS = (1.0, 0.5, 0.0)


def headroom_candidates(
    settings: DeconflictionSettings, windy: bool, bands: Sequence[SpeedLimits]
) -> tuple[float, ...]:
    """The headrooms to try, in order: the scenario's own, or the automatic choice (module
    docstring) less any that would leave some aircraft no band."""
    if settings.speed_headroom_ms is not None:
        return (settings.speed_headroom_ms,)
    if not windy:
        return (0.0,)
    fits = tuple(h for h in AUTO_HEADROOMS_MS if all(headroom_band(b, h) for b in bands))
    return fits or (0.0,)


def deconflict_with_headroom(
    deconflict: Callable[[DeconflictionSettings], FleetTiming],
    settings: DeconflictionSettings,
    candidates: Sequence[float],
) -> FleetTiming:
    """``deconflict(settings)`` with the first headroom of ``candidates`` that separates the
    fleet; the timing notes which were given up. The last failure is raised as it is, with the
    earlier ones named."""
    given_up: list[str] = []
    for k, h in enumerate(candidates):
        try:
            timing = deconflict(replace(settings, speed_headroom_ms=h))
        except DeconflictionError as exc:
            if k == len(candidates) - 1:
                if given_up:
                    raise DeconflictionError(
                        f"{exc} (with a speed headroom of {h:g} m/s; also tried "
                        f"{', '.join(given_up)})"
                    ) from exc
                raise
            given_up.append(f"{h:g} m/s")
            continue
        if len(candidates) > 1:
            why = f" ({', '.join(given_up)} left no plan)" if given_up else ""
            note = (
                f"speed headroom {h:g} m/s kept for the time-keeper at each end of every "
                f"aircraft's ground-speed band, chosen in the scenario's wind{why}"
            )
            timing = replace(timing, notes=(*timing.notes, note))
        return timing
    raise ValueError("deconflict_with_headroom: no headroom to try")
