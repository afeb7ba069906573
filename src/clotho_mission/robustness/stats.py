"""The figures of a robustness study (pure): probability of a loss of separation with its
confidence interval, distributions per pair and vehicle, the worst runs.

The interval is Clopper-Pearson's (the exact binomial interval from the beta distribution's
quantiles): it holds its coverage at every n and p, including the case that matters most here,
no loss in n runs, where it gives [0, 1 - (alpha/2)^(1/n)] (about 3.7/n at 95 %), while the
normal approximation would give a zero-width interval. It is conservative (wider than Wilson's
by a little at moderate counts); for sign-off that is the right side to err on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import beta

from clotho_mission.robustness.fleet import FleetModel
from clotho_mission.robustness.flight import RunResults

FloatArray = NDArray[np.float64]
QUANTILES = (0.0, 0.01, 0.05, 0.5, 0.95, 0.99, 1.0)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact two-sided interval for a binomial proportion, ``k`` events in ``n`` trials."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError("clopper_pearson: need 0 <= k <= n and n > 0")
    alpha = 1.0 - confidence
    lo = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return lo, hi


def _quantiles(x: FloatArray) -> dict[str, float | None]:
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return {f"p{round(q * 100)}": None for q in QUANTILES}
    values = np.quantile(finite, QUANTILES)
    return {f"p{round(q * 100)}": float(v) for q, v in zip(QUANTILES, values, strict=True)}


@dataclass(frozen=True)
class Summary:
    """A study's numbers, JSON-ready through :meth:`to_dict`."""

    runs: int
    safety_m: float
    loss_runs: int
    confidence: float
    interval: tuple[float, float]
    min_m: dict[str, float | None]  # quantiles over runs of the closest approach of any pair
    pairs: tuple[dict[str, Any], ...]
    vehicles: tuple[dict[str, Any], ...]
    worst: tuple[dict[str, Any], ...]

    @property
    def p_loss(self) -> float:
        return self.loss_runs / self.runs

    def to_dict(self) -> dict[str, Any]:
        return {
            "runs": self.runs,
            "safety_distance_m": self.safety_m,
            "loss_of_separation": {
                "runs": self.loss_runs,
                "p": self.p_loss,
                "interval": list(self.interval),
                "confidence": self.confidence,
                "method": "Clopper-Pearson (exact binomial)",
            },
            "closest_approach_m": self.min_m,
            "pairs": list(self.pairs),
            "vehicles": list(self.vehicles),
            "worst_runs": list(self.worst),
        }


def worst_run(fm: FleetModel, r: RunResults, row: int) -> dict[str, Any]:
    """What a user needs to find and replay run ``row``: seed, closest pair, when, where, draws."""
    names = fm.pair_names()
    p = int(np.argmin(r.pair_min_m[row]))
    d = r.draws
    return {
        "seed": int(r.seeds[row]),
        "min_m": float(r.pair_min_m[row, p]),
        "pair": names[p],
        "t_s": float(r.pair_t_s[row, p]),
        "east_m": float(r.pair_e_m[row, p]),
        "north_m": float(r.pair_n_m[row, p]),
        "start_error_s": {v: float(x) for v, x in zip(fm.ids, d.start_s[row], strict=True)},
        "tas_bias_ms": {v: float(x) for v, x in zip(fm.ids, d.tas_bias_ms[row], strict=True)},
        "wind_speed_ms": float(d.wind_speed_ms[row]),
        "wind_from_deg": float(d.wind_from_deg[row]),
        "arrival_error_s": {
            v: (None if np.isnan(x) else float(x))
            for v, x in zip(fm.ids, r.arrival_error_s[row], strict=True)
        },
    }


def summarize(
    fm: FleetModel, r: RunResults, *, worst: int = 5, confidence: float = 0.95
) -> Summary:
    """The study's figures over all runs of ``r``."""
    run_min = r.min_m
    loss = run_min < fm.safety_m
    k = int(np.sum(loss))
    pairs = []
    for c, name in enumerate(fm.pair_names()):
        x = r.pair_min_m[:, c]
        row = int(np.argmin(x))
        pairs.append({
            "pair": name,
            "loss_runs": int(np.sum(x < fm.safety_m)),
            "closest_approach_m": _quantiles(x),
            "worst_seed": int(r.seeds[row]),
        })  # fmt: skip
    vehicles = []
    for v, name in enumerate(fm.ids):
        e = r.arrival_error_s[:, v]
        fin = e[np.isfinite(e)]
        vehicles.append({
            "vehicle": name,
            "not_arrived": int(np.sum(~np.isfinite(e))),
            "arrival_error_s": _quantiles(e),
            "mean_s": float(np.mean(fin)) if fin.size else None,
            "std_s": float(np.std(fin)) if fin.size else None,
            "max_abs_s": float(np.max(np.abs(fin))) if fin.size else None,
            "commands_mean": float(np.mean(r.commands_sent[:, v])),
        })  # fmt: skip
    order = np.argsort(run_min, kind="stable")[:worst]
    return Summary(
        runs=r.runs,
        safety_m=fm.safety_m,
        loss_runs=k,
        confidence=confidence,
        interval=clopper_pearson(k, r.runs, confidence),
        min_m=_quantiles(run_min),
        pairs=tuple(pairs),
        vehicles=tuple(vehicles),
        worst=tuple(worst_run(fm, r, int(i)) for i in order),
    )
