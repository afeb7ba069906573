"""WGS84 <-> local East-North-Up frame at a scenario's origin, with pyproj.

The frame is PROJ's topocentric conversion: geodetic (lon, lat, h) -> geocentric (ECEF, ``cart``)
-> topocentric (``topocentric`` at the origin). It is exact (no flat-earth approximation), so a
round trip stays far below a millimetre at any distance a fixed-wing scenario spans; the tests
check < 1 mm within 100 km. Heights are ellipsoidal: an origin altitude given AMSL offsets the up
axis by the geoid undulation, which cancels in every altitude relative to home.

The pyproj ``Transformer`` is built once per origin and process, lazily (pyproj >= 3.1 makes it safe to use from
several threads); an :class:`EnuFrame` itself is an immutable value, cheap to pass and to pickle.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # pyproj is imported when a frame first converts (0.1-0.2 s): a scenario
    from pyproj import Transformer  # given in ENU metres, and `plan`'s start, need none of it

FloatArray = NDArray[np.float64]


class FrameOrigin(Protocol):
    """What a frame needs of its origin: WGS84 latitude and longitude (degrees) and the height
    (m) of the topocentric origin. :class:`clotho_mission.scenario.model.Origin` is one; geo
    knows nothing of scenarios."""

    @property
    def lat_deg(self) -> float: ...

    @property
    def lon_deg(self) -> float: ...

    @property
    def alt_m(self) -> float: ...


def _flat(a: FloatArray) -> FloatArray:
    # pyproj wants contiguous 1-D buffers; a copy also keeps broadcast views from being written to
    return np.array(a, dtype=np.float64).reshape(-1)


def _shaped(a: object, shape: tuple[int, ...]) -> FloatArray:
    return np.asarray(a, dtype=np.float64).reshape(shape)


def _pipeline(origin: FrameOrigin) -> str:
    return (
        "+proj=pipeline"
        " +step +proj=cart +ellps=WGS84"
        f" +step +proj=topocentric +ellps=WGS84 +lat_0={origin.lat_deg!r}"
        f" +lon_0={origin.lon_deg!r} +h_0={origin.alt_m!r}"
    )


@lru_cache(maxsize=16)
def _transformer_for(pipeline: str) -> Transformer:
    """The pyproj transformer of a pipeline, built once per process (5-10 ms each; a plan
    makes a frame per file and per stage, all with the same origin)."""
    from pyproj import Transformer

    return Transformer.from_pipeline(pipeline)


@dataclass(frozen=True)
class EnuFrame:
    """The local ENU frame (metres) whose origin is ``origin``; conversions are vectorised."""

    origin: FrameOrigin

    def __getstate__(self) -> dict[str, FrameOrigin]:
        # the cached transformer is rebuilt on demand, never pickled
        return {"origin": self.origin}

    def __setstate__(self, state: dict[str, FrameOrigin]) -> None:
        object.__setattr__(self, "origin", state["origin"])

    @cached_property
    def _transformer(self) -> Transformer:
        return _transformer_for(_pipeline(self.origin))

    def to_enu(
        self, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Geodetic degrees (and ellipsoidal height, m) to ENU metres; arrays broadcast.

        Returns arrays shaped like the broadcast inputs (0-d for scalars; ``float()`` them).
        """
        lat, lon, alt = np.broadcast_arrays(
            np.asarray(lat_deg, dtype=np.float64),
            np.asarray(lon_deg, dtype=np.float64),
            np.asarray(alt_m, dtype=np.float64),
        )
        # pyproj converts degrees to radians itself for a pipeline with angular input
        e, n, u = self._transformer.transform(_flat(lon), _flat(lat), _flat(alt))
        return (_shaped(e, lat.shape), _shaped(n, lat.shape), _shaped(u, lat.shape))

    def to_geodetic(
        self, east_m: ArrayLike, north_m: ArrayLike, up_m: ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """ENU metres to geodetic (lat_deg, lon_deg, alt_m); arrays broadcast like :meth:`to_enu`."""
        e, n, u = np.broadcast_arrays(
            np.asarray(east_m, dtype=np.float64),
            np.asarray(north_m, dtype=np.float64),
            np.asarray(up_m, dtype=np.float64),
        )
        lon, lat, alt = self._transformer.transform(
            _flat(e), _flat(n), _flat(u), direction="INVERSE"
        )
        return (_shaped(lat, e.shape), _shaped(lon, e.shape), _shaped(alt, e.shape))

    def to_plane(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Geodetic degrees to the scenario's plane: the tangent plane ``up = 0`` at the origin.

        Planning happens in that plane, and ``to_geodetic(e, n, 0)`` is how plane points become
        lat/lon again; this is its exact horizontal inverse: the (east, north) whose
        ``to_geodetic(east, north, 0)`` has this latitude and longitude. (Converting at the
        origin's height instead would shrink distances by (drop of the plane) / R, 1.5 mm at 5 km
        but 12 m at 100 km.) A few fixed-point steps on the height make ``up`` vanish.
        """
        lat = np.asarray(lat_deg, dtype=np.float64)
        lon = np.asarray(lon_deg, dtype=np.float64)
        height = np.full(np.broadcast_shapes(lat.shape, lon.shape), self.origin.alt_m)
        for _ in range(4):  # |up| shrinks by ~(distance / R)^2 per step: 4 steps reach < 1e-9 m
            e, n, u = self.to_enu(lat, lon, height)
            height = height - u
        return e, n

    def point_to_plane(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """One geodetic point to the scenario's plane (see :meth:`to_plane`), as floats."""
        e, n = self.to_plane(lat_deg, lon_deg)
        return (float(e), float(n))

    def point_to_enu(
        self, lat_deg: float, lon_deg: float, alt_m: float = 0.0
    ) -> tuple[float, float, float]:
        """One geodetic point to ENU metres, as plain floats."""
        e, n, u = self.to_enu(lat_deg, lon_deg, alt_m)
        return (float(e), float(n), float(u))

    def point_to_geodetic(
        self, east_m: float, north_m: float, up_m: float = 0.0
    ) -> tuple[float, float, float]:
        """One ENU point to (lat_deg, lon_deg, alt_m), as plain floats."""
        lat, lon, alt = self.to_geodetic(east_m, north_m, up_m)
        return (float(lat), float(lon), float(alt))
