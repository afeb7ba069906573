"""The run-in legs of holds, flown many at once and remembered (pure).

A hold's run-in (:func:`clotho_mission.safety.occupancy.runin_phase`) is the release flight from
points spread round its circle into A, each timed to pass A at t = 0. It is a pure function of
the hold's centre, signed radius, A, the speeds (the hold's and the run-in's) and the release model (not of the altitudes), and
it costs a time-step integration, so:

* :func:`runin_legs` flies every leg it is asked for that it has not flown yet in one batch
  (:func:`clotho_mission.flight.l1_batch.fly_legs`: a fleet's run-ins cost about one aircraft's);
* the legs are remembered by their exact inputs (the last :data:`MEMO_SIZE`), so placement, which
  tries several altitudes and distances for one hold, and the two whole-flight checks (as planned
  and as commanded) fly each distinct leg once.

The results are the same arrays as flying each leg alone.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clotho_mission.flight.l1_batch import ReleaseLeg, SpeedRamp, fly_legs
from clotho_mission.flight.release_model import PursuitModel
from clotho_mission.mission.autopilot_speed import ARDUPLANE

FloatArray = NDArray[np.float64]

#: run-in legs remembered (like the cache it replaces: a plan's holds and candidates fit)
MEMO_SIZE = 256


class RunInKey(NamedTuple):
    """Everything a run-in's legs depend on (ENU m, m/s; ``signed_radius_m`` > 0: clockwise)."""

    east_m: float
    north_m: float
    signed_radius_m: float
    a_en: tuple[float, float]
    speed_ms: float
    model: PursuitModel
    phases: int
    sample_dt_s: float
    #: the true airspeed flown in the hold, when faster than ``speed_ms`` (0: the same): the
    #: release's DO_CHANGE_SPEED slows the run-in to ``speed_ms`` (mission.hold_speed)
    hold_speed_ms: float = 0.0


class RunInLegs(NamedTuple):
    """Release legs on a grid of t (passing A at t = 0): t (T,), east and north (K, T) of each
    release point, and each point's time from its release to A (K,)."""

    t_s: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    pass_s: FloatArray


_MEMO: OrderedDict[RunInKey, RunInLegs] = OrderedDict()


def clear_memo() -> None:
    """Forget every remembered leg (tests and benchmarks that time a cold start)."""
    _MEMO.clear()


def remembered(key: RunInKey) -> bool:
    """Whether the legs of ``key`` are flown already (then :func:`runin_legs` only looks)."""
    return key in _MEMO


def runin_legs(keys: Sequence[RunInKey]) -> list[RunInLegs]:
    """The legs of every key, flying those not remembered in one batch per release model.

    The answer is assembled from what was remembered and what was flown, not read back from the
    memo: a batch of more than :data:`MEMO_SIZE` new legs (a fleet of 300) pushes its own first
    legs out of it."""
    legs: dict[RunInKey, RunInLegs] = {}
    for key in dict.fromkeys(keys):
        if key in _MEMO:
            _MEMO.move_to_end(key)
            legs[key] = _MEMO[key]
    missing = [k for k in dict.fromkeys(keys) if k not in legs]
    for model in dict.fromkeys(k.model for k in missing):
        batch = [k for k in missing if k.model == model]
        flown = fly_legs([_leg(k) for k in batch], model, record=True)
        for key, (result, track) in zip(batch, flown):
            assert track is not None
            legs[key] = _on_grid(key, result - model.lag_s, track)
            _remember(key, legs[key])
    return [legs[key] for key in keys]


def _remember(key: RunInKey, legs: RunInLegs) -> None:
    _MEMO[key] = legs
    while len(_MEMO) > MEMO_SIZE:
        _MEMO.popitem(last=False)


def _leg(key: RunInKey) -> ReleaseLeg:
    """The release states round the circle (tangent, at the loiter's turn rate) into A, tracking
    the line from the centre (as ArduPlane flies a release: flight.release_model)."""
    radius = abs(key.signed_radius_m)
    sense = -1.0 if key.signed_radius_m > 0 else 1.0  # ArduPilot: param3 > 0 loiters clockwise
    angle = np.linspace(0.0, 2 * math.pi, key.phases, endpoint=False)
    east = key.east_m + radius * np.cos(angle)
    north = key.north_m + radius * np.sin(angle)
    heading = angle + sense * math.pi / 2
    hold_speed = key.hold_speed_ms if key.hold_speed_ms > 0 else key.speed_ms
    rate = sense * hold_speed / radius
    return ReleaseLeg(
        east, north, heading, hold_speed, key.a_en, rate, (key.east_m, key.north_m),
        None if hold_speed == key.speed_ms
        else SpeedRamp(key.speed_ms, *ARDUPLANE.step_timing(hold_speed, key.speed_ms)),
    )  # fmt: skip


def _on_grid(key: RunInKey, pass_s: FloatArray, xy: FloatArray) -> RunInLegs:
    """Positions every ``sample_dt_s`` before the passage of A, from the flown steps."""
    model = key.model
    pass_s = np.where(np.isfinite(pass_s), pass_s, model.max_time_s)
    t_max = float(np.max(pass_s))
    grid = np.arange(-t_max, key.sample_dt_s / 2, key.sample_dt_s)
    grid[-1] = 0.0
    steps = np.arange(xy.shape[0]) * model.dt_s
    east_k = np.empty((key.phases, len(grid)))
    north_k = np.empty((key.phases, len(grid)))
    for k in range(key.phases):
        since_release = grid + pass_s[k]
        east_k[k] = np.interp(since_release, steps, xy[:, k, 0])
        north_k[k] = np.interp(since_release, steps, xy[:, k, 1])
    return RunInLegs(grid, east_k, north_k, pass_s)
