"""Local tangent-plane geodesy shared by the service and the plant (pure).

A flat-earth (local NED) projection about an origin using the WGS-84 meridian and
prime-vertical radii of curvature at the origin's latitude.  Over the few kilometres of
a collision-avoidance picture the error is centimetres (it grows with the square of the
distance from the origin), far below GNSS and AIS position noise.

MAVLink carries latitude/longitude as degE7 integers; those conversions live at the wire
edge (``deg_to_e7`` / ``e7_to_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """Local NED frame (north_m, east_m) about ``(origin_lat_deg, origin_lon_deg)``."""

    origin_lat_deg: float
    origin_lon_deg: float
    #: meridian (north) and prime-vertical (east, times cos lat) radii at the origin (derived once)
    _radii_m: tuple[float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (-90.0 < self.origin_lat_deg < 90.0) or not math.isfinite(self.origin_lat_deg):
            raise ValueError(f"origin_lat_deg must be in (-90, 90), got {self.origin_lat_deg!r}")
        if not (-180.0 <= self.origin_lon_deg <= 180.0) or not math.isfinite(self.origin_lon_deg):
            raise ValueError(f"origin_lon_deg must be in [-180, 180], got {self.origin_lon_deg!r}")
        lat = math.radians(self.origin_lat_deg)
        s2 = math.sin(lat) ** 2
        denom = math.sqrt(1.0 - WGS84_E2 * s2)
        r_meridian = WGS84_A_M * (1.0 - WGS84_E2) / denom**3
        r_normal = WGS84_A_M / denom
        object.__setattr__(self, "_radii_m", (r_meridian, r_normal * math.cos(lat)))

    def to_ned(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(lat, lon) in degrees -> (north_m, east_m) from the origin."""
        r_n, r_e = self._radii_m
        dlon = (lon_deg - self.origin_lon_deg + 180.0) % 360.0 - 180.0
        return (
            math.radians(lat_deg - self.origin_lat_deg) * r_n,
            math.radians(dlon) * r_e,
        )

    def to_geodetic(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(north_m, east_m) -> (lat_deg, lon_deg)."""
        r_n, r_e = self._radii_m
        lat = self.origin_lat_deg + math.degrees(north_m / r_n)
        lon = self.origin_lon_deg + math.degrees(east_m / r_e)
        lon = (lon + 180.0) % 360.0 - 180.0
        return lat, lon


def deg_to_e7(value_deg: float) -> int:
    """Degrees -> MAVLink degE7 integer."""
    return int(round(value_deg * 1e7))


def e7_to_deg(value_e7: int) -> float:
    """MAVLink degE7 integer -> degrees."""
    return value_e7 * 1e-7
