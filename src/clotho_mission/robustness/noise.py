"""Counter-based random numbers, vectorised with numpy (pure, deterministic).

A value is a hash of (seed, stream, counter): SplitMix64's finaliser (Steele, Lea & Flood,
"Fast splittable pseudorandom number generators", OOPSLA 2014) applied to a key mixed from the
run's seed and the stream, then to the key plus the counter times the golden-ratio increment.
No generator state is carried, so the numbers a run draws do not depend on which other runs
share its batch, process or node: that is what lets a single seed replay bit for bit and lets
the local and the distributed engines give the same numbers.

Streams name what a number is for (the start error of vehicle 3, the gust of vehicle 3 at the
k-th update, ...); callers pass a distinct stream per purpose.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
U64 = NDArray[np.uint64]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


def _mix(x: U64) -> U64:
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


def _u64(value: ArrayLike) -> U64:
    return np.asarray(value).astype(np.uint64)


def stream_key(seed: ArrayLike, stream: ArrayLike) -> U64:
    """The key of (seed, stream): what :func:`uniform` mixes the counter into. A flight that
    draws the same stream at many counters computes it once (:func:`uniform_keyed`)."""
    with np.errstate(over="ignore"):
        return _mix(_u64(seed) * _GOLDEN + _mix(_u64(stream) + _GOLDEN))


def uniform_keyed(key: U64, counter: ArrayLike = 0) -> FloatArray:
    """:func:`uniform` from a :func:`stream_key` (the same numbers, bit for bit)."""
    with np.errstate(over="ignore"):
        bits = _mix(key + (_u64(counter) + np.uint64(1)) * _GOLDEN)
    return ((bits >> _S11).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def uniform(seed: ArrayLike, stream: ArrayLike, counter: ArrayLike = 0) -> FloatArray:
    """Uniform numbers in (0, 1), one per broadcast element of (seed, stream, counter)."""
    return uniform_keyed(stream_key(seed, stream), counter)


def pair_keys(seed: ArrayLike, stream: ArrayLike) -> tuple[U64, U64]:
    """The two keys :func:`normal_pair` draws its uniforms from."""
    s = _u64(stream) * np.uint64(2)
    return stream_key(seed, s), stream_key(seed, s + np.uint64(1))


def normal_pair_keyed(
    keys: tuple[U64, U64], counter: ArrayLike = 0, *, second: bool = True
) -> tuple[FloatArray, FloatArray | None]:
    """:func:`normal_pair` from :func:`pair_keys` (bit for bit); ``second=False`` skips the
    second normal (None)."""
    u1 = uniform_keyed(keys[0], counter)
    u2 = uniform_keyed(keys[1], counter)
    r = np.sqrt(-2.0 * np.log(u1))
    angle = 2.0 * np.pi * u2
    return r * np.cos(angle), (r * np.sin(angle) if second else None)


def normal_pair(
    seed: ArrayLike, stream: ArrayLike, counter: ArrayLike = 0
) -> tuple[FloatArray, FloatArray]:
    """Two independent standard normals per element (Box-Muller on two uniforms)."""
    a, b = normal_pair_keyed(pair_keys(seed, stream), counter)
    assert b is not None
    return a, b


def normal(seed: ArrayLike, stream: ArrayLike, counter: ArrayLike = 0) -> FloatArray:
    """One standard normal per element."""
    return normal_pair_keyed(pair_keys(seed, stream), counter, second=False)[0]
