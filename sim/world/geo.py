"""The local metric frame of a map and its anchoring to latitude/longitude.

A map's planar frame is a transverse Mercator projection on the WGS84 ellipsoid
centred on the map (scale 1 at the central meridian, x east, y north, metres),
computed with pyproj. Over the 40 km of Main Road 62 its scale error is below
2e-5, so distances in the frame are ground distances to 1 mm per 50 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pyproj
from numpy.typing import ArrayLike, NDArray

#: a local frame where a map names no projection (transverse Mercator about 0, 0)
LOCAL_PROJECTION = "+proj=tmerc +lat_0=0 +lon_0=0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"


def tmerc(lat0: float, lon0: float) -> str:
    """PROJ string of the transverse Mercator frame centred on ``(lat0, lon0)`` [deg]."""
    return (
        f"+proj=tmerc +lat_0={lat0} +lon_0={lon0} +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
    )


def authors_xy(lat: ArrayLike, lon: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The authors' planar approximation: ``x = lon*40075000*cos(lat)/360``, ``y = lat*111320``."""
    lat_a, lon_a = np.asarray(lat, float), np.asarray(lon, float)
    return lon_a * 40075000.0 * np.cos(np.radians(lat_a)) / 360.0, lat_a * 111320.0


@dataclass(frozen=True)
class LocalFrame:
    """A PROJ-defined planar frame with conversions to and from WGS84."""

    projection: str

    @cached_property
    def _forward(self) -> pyproj.Transformer:
        return pyproj.Transformer.from_crs("EPSG:4326", self.projection, always_xy=True)

    @cached_property
    def _inverse(self) -> pyproj.Transformer:
        return pyproj.Transformer.from_crs(self.projection, "EPSG:4326", always_xy=True)

    def to_xy(
        self, lat: ArrayLike, lon: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Latitude/longitude [deg] to frame coordinates [m]."""
        x, y = self._forward.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x, float), np.asarray(y, float)

    def to_latlon(
        self, x: ArrayLike, y: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Frame coordinates [m] to latitude/longitude [deg]."""
        lon, lat = self._inverse.transform(np.asarray(x, float), np.asarray(y, float))
        return np.asarray(lat, float), np.asarray(lon, float)
