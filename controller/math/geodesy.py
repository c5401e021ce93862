"""Local NED about home <-> WGS-84 latitude, longitude and altitude.

The simulator flies in a local NED frame whose origin is home (on the
ground). Ground tools speak geodetic coordinates, so every position crossing
the MAVLink boundary goes through here (:mod:`link.geodesy` is this module), and
so does every position the flight log gives as latitude and longitude
(:mod:`controller.flightlog`). The conversion is the exact local
tangent plane: geodetic -> ECEF -> rotation into north/east/down at home (and
back, ECEF -> geodetic by fixed-point iteration), not a flat-earth
approximation, so a round trip is exact to well below a millimetre at the
ranges a mission covers. Altitudes are metres above mean sea level (the
ellipsoid is used as the reference; no geoid model, like most SITLs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Home", "HomeError"]

WGS84_A = 6378137.0  # m, semi-major axis
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
    return ((n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon), (n * (1.0 - WGS84_E2) + alt_m) * s)


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - WGS84_E2))
    alt = 0.0
    for _ in range(8):  # converges to < 1e-12 rad in 3-4 iterations near the surface
        s = math.sin(lat)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
        alt = p / math.cos(lat) - n if abs(lat) < math.radians(89.0) else z / s - n * (1.0 - WGS84_E2)
        lat = math.atan2(z, p * (1.0 - WGS84_E2 * n / (n + alt)))
    return math.degrees(lat), math.degrees(lon), alt


class HomeError(ValueError):
    """A home that is not one: not finite, at a pole, out of range, or not ``LAT,LON,ALT``."""


@dataclass(frozen=True)
class Home:
    """The origin of the local NED frame."""

    lat: float  # deg, WGS-84
    lon: float  # deg
    alt: float  # m above mean sea level

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat) and math.isfinite(self.lon) and math.isfinite(self.alt)):
            raise HomeError(f"home {self.lat}, {self.lon}, {self.alt}: not finite")
        if not -90.0 < self.lat < 90.0:  # the tangent plane is undefined at a pole
            raise HomeError(f"home latitude {self.lat} outside (-90, 90)")
        if not -180.0 <= self.lon <= 180.0:
            raise HomeError(f"home longitude {self.lon} outside [-180, 180]")
        if not -1000.0 <= self.alt <= 10000.0:
            raise HomeError(f"home altitude {self.alt} m outside [-1000, 10000]")
        lat, lon = math.radians(self.lat), math.radians(self.lon)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        # Rows: north, east, down unit vectors in ECEF.
        object.__setattr__(self, "_r", ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl)))
        object.__setattr__(self, "_o", _ecef(self.lat, self.lon, self.alt))

    @classmethod
    def parse(cls, text: str) -> "Home":
        """``"lat,lon,alt"`` (degrees, degrees, metres AMSL)."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 3:
            raise HomeError(f"home {text!r}: expected LAT,LON,ALT")
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError as exc:
            raise HomeError(f"home {text!r}: expected three numbers LAT,LON,ALT") from exc
        return cls(lat, lon, alt)

    def to_ned(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        """Geodetic (deg, deg, m AMSL) -> NED about home (m)."""
        x, y, z = _ecef(lat, lon, alt)
        ox, oy, oz = self._o
        d = (x - ox, y - oy, z - oz)
        return tuple(r[0] * d[0] + r[1] * d[1] + r[2] * d[2] for r in self._r)  # type: ignore[return-value]

    def to_geodetic(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        """NED about home (m) -> geodetic (deg, deg, m AMSL)."""
        r = self._r
        ox, oy, oz = self._o
        x = ox + r[0][0] * north + r[1][0] * east + r[2][0] * down
        y = oy + r[0][1] * north + r[1][1] * east + r[2][1] * down
        z = oz + r[0][2] * north + r[1][2] * east + r[2][2] * down
        return _geodetic(x, y, z)
