"""Geodetic <-> local frame conversion.

The local frame is a tangent plane at an origin (latitude, longitude):
x east, y north [m] (ENU). Over a lake (a few km) the flat-earth mapping with
the WGS-84 meridional and prime-vertical radii of curvature at the origin is
accurate to well under a centimetre per 100 m, far below GPS noise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hqp_caging.errors import ConfigError

__all__ = ["ECHO_PARK_LAKE", "WGS84_SEMI_MAJOR_M", "GeoOrigin", "dms_to_degrees"]

#: WGS-84 semi-major axis (equatorial radius) [m].
WGS84_SEMI_MAJOR_M = 6378137.0
_A = WGS84_SEMI_MAJOR_M
_F = 1.0 / 298.257223563  # WGS-84 flattening
_E2 = _F * (2.0 - _F)


def dms_to_degrees(deg: float, minutes: float, seconds: float, hemisphere: str) -> float:
    """Degrees, minutes, seconds and N/S/E/W to signed decimal degrees."""
    value = abs(deg) + minutes / 60.0 + seconds / 3600.0
    if hemisphere not in ("N", "S", "E", "W"):
        raise ConfigError("hemisphere", hemisphere, "must be one of N, S, E, W")
    return -value if hemisphere in ("S", "W") else value


class GeoOrigin(NamedTuple):
    """Origin of the local frame.

    Attributes:
        lat: latitude [deg], positive north.
        lon: longitude [deg], positive east.
    """

    lat: float
    lon: float

    def _radii(self) -> tuple[float, float]:
        phi = math.radians(self.lat)
        s2 = math.sin(phi) ** 2
        r_n = _A / math.sqrt(1.0 - _E2 * s2)  # prime vertical
        r_m = _A * (1.0 - _E2) / (1.0 - _E2 * s2) ** 1.5  # meridional
        return r_m, r_n * math.cos(phi)

    def to_local(self, lat: float, lon: float) -> tuple[float, float]:
        """Latitude/longitude [deg] to local (x east, y north) [m]."""
        r_m, r_p = self._radii()
        dlon = (lon - self.lon + 180.0) % 360.0 - 180.0
        return (math.radians(dlon) * r_p, math.radians(lat - self.lat) * r_m)

    def to_geodetic(self, x: float, y: float) -> tuple[float, float]:
        """Local (x east, y north) [m] to latitude/longitude [deg]."""
        r_m, r_p = self._radii()
        return (self.lat + math.degrees(y / r_m), self.lon + math.degrees(x / r_p))


#: Echo Park Lake, Los Angeles: 34 deg 4' 22.06" N, 118 deg 15' 38.74" W (paper section VI).
ECHO_PARK_LAKE = GeoOrigin(dms_to_degrees(34, 4, 22.06, "N"), dms_to_degrees(118, 15, 38.74, "W"))
