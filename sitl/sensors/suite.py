"""Which sensors the simulated vehicle carries, with what parameters, where its home is.

:class:`SensorConfig` is the whole description (each sensor's parameters or
``None`` for none, the home position the magnetometer and barometer need);
:func:`parse_overrides` sets any parameter from the command line as
``SENSOR.FIELD=VALUE`` (``imu.gyro.noise_density=3e-4``, ``gps.rate_hz=5``,
``mag.noise_sigma=0.01,0.01,0.02``), refusing unknown names and bad values
by name. The sampling itself runs inside :mod:`sitl.physics.world`'s kernel.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from controller.params import check_fields
from sitl.sensors.barometer import BaroParams
from controller.model.home import DEFAULT_HOME
from sitl.sensors.gps import GpsParams
from sitl.sensors.imu import ImuParams
from sitl.sensors.magnetometer import MagParams

__all__ = ["SensorConfig", "parse_overrides", "parse_home"]


@dataclass(frozen=True)
class SensorConfig:
    imu: ImuParams | None = field(default_factory=ImuParams)  # sampled at every plant step
    mag: MagParams | None = field(default_factory=MagParams)
    baro: BaroParams | None = field(default_factory=BaroParams)
    gps: GpsParams | None = field(default_factory=GpsParams)
    home_lat: float = DEFAULT_HOME[0]  # deg, where NED's origin is: the magnetic field there
    home_lon: float = DEFAULT_HOME[1]  # deg
    home_alt: float = DEFAULT_HOME[2]  # m above mean sea level: the barometer's altitude at down = 0

    def __post_init__(self) -> None:
        check_fields(self, signed=("home_lat", "home_lon", "home_alt"))
        if not -90.0 <= self.home_lat <= 90.0:
            raise ValueError(f"SensorConfig.home_lat: {self.home_lat!r} is not a latitude")


def parse_home(text: str) -> tuple[float, float, float]:
    """``"LAT,LON,ALT"`` (deg, deg, m AMSL) as floats; ``ValueError`` naming what is wrong."""
    try:
        lat, lon, alt = (float(a) for a in text.split(","))
    except ValueError:
        raise ValueError(f"--home {text!r}: expected LAT,LON,ALT") from None
    SensorConfig(home_lat=lat, home_lon=lon, home_alt=alt)  # checks the numbers
    return lat, lon, alt


def _coerce(current, text: str, name: str):
    try:
        if isinstance(current, tuple):
            vals = tuple(float(a) for a in text.split(",")) if text.strip() else ()
            if current and len(vals) != len(current) and not isinstance(current[0], tuple):
                raise ValueError
            return vals
        if isinstance(current, bool):
            return text.lower() in ("1", "true", "yes", "on")
        if isinstance(current, int):
            return int(text)
        return float(text)
    except ValueError:
        raise ValueError(f"sensor parameter {name}: {text!r} is not a valid value") from None


def _replace_path(obj, path: list[str], text: str, full: str):
    head = path[0]
    names = {f.name for f in dataclasses.fields(obj)}
    if head not in names:
        raise ValueError(f"sensor parameter {full}: {type(obj).__name__} has no field {head!r} "
                         f"(fields: {', '.join(sorted(names))})")
    current = getattr(obj, head)
    if len(path) == 1:
        if dataclasses.is_dataclass(current):
            raise ValueError(f"sensor parameter {full}: say which field of {head}")
        return dataclasses.replace(obj, **{head: _coerce(current, text, full)})
    if current is None:
        raise ValueError(f"sensor parameter {full}: the {head} is off")
    return dataclasses.replace(obj, **{head: _replace_path(current, path[1:], text, full)})


def parse_overrides(config: SensorConfig, items: list[str]) -> SensorConfig:
    """``config`` with each ``SENSOR.FIELD=VALUE`` of ``items`` applied (``ValueError`` naming a bad one)."""
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"sensor parameter {item!r}: expected NAME=VALUE, e.g. gps.rate_hz=5")
        config = _replace_path(config, name.strip().split("."), value.strip(), name.strip())
    return config
