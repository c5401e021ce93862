"""The simulator's surroundings from the command line: sensors, wind, gusts, GPS outages, the seed.

``python -m sitl`` takes (:func:`add_environment_arguments`)::

    --sensors                      simulate IMU, magnetometer, barometer and GPS (PX4's SITL defaults)
    --sensor-param NAME=VALUE      set one sensor parameter, e.g. gps.rate_hz=5 (repeatable)
    --gps-outage START,DURATION    no GPS fix from START for DURATION s of simulated time (repeatable)
    --wind none|light|moderate|severe    Dryden turbulence intensity (W20 15 / 30 / 45 kt)
    --wind-mean N,E,D              the constant wind, m/s NED
    --gust START,RISE,HOLD,N,E,D   a 1-cosine gust (s, s, s, m/s NED; repeatable)
    --seed N                       the one seed of every random number (default 0)
    --home LAT,LON,ALT             where home is (deg, deg, m AMSL): magnetic field, barometer

and :func:`environment_from_args` turns them into an :class:`Environment`:
the plant options (the wind's drag) and the :class:`sitl.physics.world.World`
to wrap the plant in. Without any of them the simulator is what it was: the
bare plant and ``StateMsg``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace

from sitl.physics.wind import TURBULENCE_W20, Gust, WindParams
from sitl.sensors.suite import DEFAULT_HOME, SensorConfig, parse_home, parse_overrides

__all__ = ["add_environment_arguments", "environment_from_args", "Environment"]


def add_environment_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("sensors and wind")
    g.add_argument("--sensors", action="store_true",
                   help="simulate IMU (1 kHz), magnetometer, barometer and GPS with PX4's SITL noise and send "
                        "their samples with the state (for a controller with --estimator ekf)")
    g.add_argument("--sensor-param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a sensor parameter, e.g. imu.gyro.noise_density=3e-4, gps.rate_hz=5, "
                        "mag.noise_sigma=0.01,0.01,0.02 (repeatable; names are the fields of sitl.sensors)")
    g.add_argument("--gps-outage", action="append", default=[], metavar="START,DURATION",
                   help="no GPS fix from START for DURATION s of simulated time (repeatable)")
    g.add_argument("--wind", choices=tuple(TURBULENCE_W20), default="none",
                   help="Dryden turbulence (MIL-F-8785C): light, moderate, severe (default none)")
    g.add_argument("--wind-mean", default=None, metavar="N,E,D", help="constant wind, m/s NED (default none)")
    g.add_argument("--gust", action="append", default=[], metavar="START,RISE,HOLD,N,E,D",
                   help="a 1-cosine gust: start s, rise s, hold s, amplitude m/s NED (repeatable)")
    g.add_argument("--seed", type=int, default=0, help="seed of every random number: sensors, turbulence (default 0)")
    g.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                   help="home (deg, deg, m AMSL) for the magnetic field and the barometer "
                        f"(default {','.join(map(str, DEFAULT_HOME))}, the adapter's)")


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(a) for a in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise ValueError(f"{what} {text!r}: expected {n} comma-separated numbers")
    return vals


@dataclass(frozen=True)
class Environment:
    sensors: SensorConfig | None
    wind: WindParams | None
    seed: int
    home: tuple[float, float, float]

    @property
    def plant_options(self) -> dict:
        """Keyword arguments of :func:`sitl.physics.factory.build_plant` for this wind."""
        return {"wind": self.wind, "home_alt": self.home[2]}

    def world(self, plant):
        """``plant`` wrapped in a :class:`~sitl.physics.world.World`, or ``plant`` itself when there is
        nothing around it."""
        if self.sensors is None and self.wind is None:
            return plant
        from sitl.physics.world import World

        return World(plant, sensors=self.sensors, wind=self.wind, seed=self.seed)


def environment_from_args(args) -> Environment:
    """The :class:`Environment` of parsed arguments; ``ValueError`` naming what is wrong."""
    home = parse_home(args.home) if args.home else DEFAULT_HOME
    sensors = None
    extra = bool(args.sensor_param or args.gps_outage)
    if args.sensors or extra:
        if not args.sensors:
            raise ValueError("--sensor-param and --gps-outage need --sensors")
        sensors = SensorConfig(home_lat=home[0], home_lon=home[1], home_alt=home[2])
        sensors = parse_overrides(sensors, list(args.sensor_param))
        outages = tuple(_floats(o, 2, "--gps-outage") for o in args.gps_outage)
        if outages:
            if sensors.gps is None:
                raise ValueError("--gps-outage: there is no GPS receiver")
            sensors = replace(sensors, gps=replace(sensors.gps, outages=sensors.gps.outages + outages))
    gusts = tuple(Gust(*v[:3], amplitude_ned=v[3:]) for v in (_floats(g, 6, "--gust") for g in args.gust))
    mean = _floats(args.wind_mean, 3, "--wind-mean") if args.wind_mean else (0.0, 0.0, 0.0)
    wind = WindParams(mean_ned=mean, turbulence=args.wind, gusts=gusts)
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed}: must not be negative")
    return Environment(sensors, wind if wind.active else None, args.seed, home)
