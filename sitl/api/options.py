"""How a :class:`~sitl.api.vehicle.Vehicle` is started: every option in one validated frozen dataclass.

:class:`VehicleOptions` checks each option when it is made and raises one
:class:`~sitl.api.errors.VehicleError` naming the first that is wrong, so a
vehicle that starts has options that make sense (a port that is free, a
controller that exists, an estimator that has the sensors it flies on).
The names a choice is made from are the owning modules' (controllers:
``controller/scenarios/paper.toml``; estimators: :mod:`controller.estimation.base`;
wind levels: :mod:`sitl.physics.wind`; disturbances: :mod:`sitl.physics.disturbances`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from controller.estimation.base import DEFAULT_ESTIMATOR, ESTIMATORS, needs_sensors
from link.mission.files import Home, MissionFileError
from sitl.api.errors import VehicleError
from sitl.physics.disturbances import DISTURBANCE_NAMES
from sitl.physics.wind import WIND_LEVELS

__all__ = ["VehicleOptions", "controller_names", "READY_TIMEOUT_S", "RECORD_FORMATS", "UTC_START"]

READY_TIMEOUT_S = 180.0  # s for the stack and a ready vehicle (numba compiles every kernel on a fresh install)
RECORD_FORMATS = ("parquet", "csv")
#: UTC of simulated time 0 in a vehicle's flight logs unless told otherwise: fixed, so the same flight gives
#: the same log bytes (``vtol-sitl up`` takes the wall clock instead)
UTC_START = "2025-01-01T12:00:00Z"


def controller_names() -> list[str]:
    """The controllers a vehicle can fly: the ``[[controllers]]`` of ``controller/scenarios/paper.toml``.

    Returns
    -------
    list of str
        The names ``Vehicle(controller=...)`` takes.

    Examples
    --------
    >>> controller_names()
    ['wang_su_paper', 'wang_su_repaired', 'se3', 'backstepping']
    """
    from controller.scenario import load_scenario

    return [c.name for c in load_scenario("paper").controllers]


def _udp_in_use(port: int) -> bool:
    from controller.transport.ports import udp_port_free

    return not udp_port_free(port)


def _home(home) -> Home | None:
    if home is None or isinstance(home, Home):
        return home
    try:
        if isinstance(home, str):
            return Home.parse(home)
        return Home(*(float(v) for v in home))
    except (MissionFileError, TypeError, ValueError) as exc:
        raise VehicleError(f"home {home!r}: {exc}") from None


@dataclass(frozen=True)
class VehicleOptions:
    """The options of a :class:`~sitl.api.vehicle.Vehicle` (all but its mission), checked when made.

    Parameters
    ----------
    controller : str
        A controller of :func:`controller_names` (default ``wang_su_repaired``).
    disturbance : str, optional
        The simulator's external disturbance, one of :data:`sitl.physics.disturbances.DISTURBANCE_NAMES`
        (default: the simulator's own, none).
    home : str or (lat, lon, alt) or Home, optional
        deg, deg, m AMSL (default: the mission's, else :data:`controller.model.home.DEFAULT_HOME`).
    speed : float, optional
        None (default): stepped clock; N >= 0: free-running at N x the wall
        clock (0: as fast as lockstep allows).
    pace : float
        Stepped clock: the pacing inside ``run_for`` (0, the default: as
        fast as lockstep allows; 1: real time).
    seed : int
        Seed of everything random in the simulator.
    artifacts : path, optional
        Folder for the logs, tlogs and records, kept after ``close``
        (default: a temporary folder, removed unless ``keep``).
    keep : bool
        Keep the temporary folder.
    record_format : {"parquet", "csv"}
        Format of the full-rate record written at ``close``.
    gcs_port, mavlink_port, mavsdk_port : int, optional
        UDP ports (127.0.0.1): where the vehicle's ground station listens, where the adapter
        listens, where it also sends for MAVSDK (default: free ones).
    mavsdk : bool
        The adapter also sends to the vehicle's ``mavsdk_address`` (default True).
    check_every : float
        s, simulated: how often ``run_until`` looks at its predicate (default 0.5).
    ready_timeout : float
        s, wall: for the stack to start and the vehicle to be ready.
    estimator : str
        What the controller flies on, one of :data:`controller.estimation.base.ESTIMATORS`: the
        simulator's state (``truth``: :data:`~controller.estimation.base.DEFAULT_ESTIMATOR`, so a test's
        figures are the controller's alone) or the EKF on the simulated sensors (``ekf``:
        :data:`~controller.estimation.base.FLIGHT_ESTIMATOR`, ``vtol-sitl up``'s and ``fly``'s; needs
        ``sensors``).
    sensors : bool
        Simulate the sensors (PX4 SITL's noise, seeded by ``seed``; default False).
    wind : str
        Dryden turbulence (seeded by ``seed``), one of :data:`sitl.physics.wind.WIND_LEVELS`.
    gains : path, optional
        A gains file (:mod:`controller.gains_file`, what ``vtol-sitl tune``
        writes) over the controller's gains; checked here.
    utc_start : str
        UTC time (ISO 8601) of simulated time 0 in the flight logs (default
        ``UTC_START``, fixed; ``"wall"``: the wall clock at start).
    ulog : bool
        Write the flight log :attr:`~sitl.api.vehicle.Vehicle.ulog` (default True).
    ulog_full_rate : bool
        Log every topic every control step (500 Hz) instead of at PX4's intervals.
    px4_logs : bool
        Also write PX4's flight logs as ``vtol-sitl up`` does: ``log/YYYY-MM-DD/HH_MM_SS.ulg`` in the
        folder, one per armed flight (``SDLOG_MODE``), listed over MAVLink beside ``flight.ulg``.
    """

    controller: str = "wang_su_repaired"
    disturbance: str | None = None
    home: Home | str | Sequence[float] | None = None
    speed: float | None = None
    pace: float = 0.0
    seed: int = 0
    artifacts: str | os.PathLike | None = None
    keep: bool = False
    record_format: str = "parquet"
    gcs_port: int | None = None
    mavlink_port: int | None = None
    mavsdk_port: int | None = None
    mavsdk: bool = True
    check_every: float = 0.5
    ready_timeout: float = READY_TIMEOUT_S
    estimator: str = DEFAULT_ESTIMATOR
    sensors: bool = False
    wind: str = "none"
    gains: str | os.PathLike | None = None
    utc_start: str = UTC_START
    ulog: bool = True
    ulog_full_rate: bool = False
    px4_logs: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller", self.controller or "wang_su_repaired")
        if self.controller not in (names := controller_names()):
            raise VehicleError(f"controller {self.controller!r}: no such controller (one of {', '.join(names)})")
        if self.disturbance is not None and self.disturbance not in DISTURBANCE_NAMES:
            raise VehicleError(f"disturbance {self.disturbance!r}: one of {', '.join(DISTURBANCE_NAMES)}")
        speed, pace = self.speed, self.pace
        if speed is not None and not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0):
            raise VehicleError(f"speed {speed!r}: None (stepped) or a number >= 0")
        if not (isinstance(pace, (int, float)) and math.isfinite(pace) and pace >= 0):
            raise VehicleError(f"pace {pace!r}: a number >= 0 (0: as fast as lockstep allows)")
        if self.record_format not in RECORD_FORMATS:
            raise VehicleError(f"record_format {self.record_format!r}: 'parquet' or 'csv'")
        if not (math.isfinite(self.check_every) and self.check_every > 0):
            raise VehicleError(f"check_every {self.check_every!r}: a positive number of simulated seconds")
        for what in ("gcs_port", "mavlink_port", "mavsdk_port"):
            port = getattr(self, what)
            if port is not None and (not isinstance(port, int) or not 1 <= port <= 65535):
                raise VehicleError(f"{what} {port!r}: not a UDP port")
            if port is not None and _udp_in_use(port):
                raise VehicleError(f"{what} {port}: UDP port 127.0.0.1:{port} is in use")
        if self.estimator not in ESTIMATORS or self.wind not in WIND_LEVELS:
            raise VehicleError(f"estimator {self.estimator!r} ({', '.join(ESTIMATORS)}), wind {self.wind!r} "
                               f"({', '.join(WIND_LEVELS)})")
        if needs_sensors(self.estimator) and not self.sensors:
            raise VehicleError(f"estimator {self.estimator!r} flies on the sensors: sensors=True, or "
                               f"estimator={DEFAULT_ESTIMATOR!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise VehicleError(f"seed {self.seed!r}: an integer >= 0")
        if self.utc_start != "wall":
            from controller.flightlog.store import utc_from_text

            try:
                utc_from_text(self.utc_start)
            except (ValueError, TypeError, AttributeError) as exc:
                raise VehicleError(f"utc_start: {exc}") from None
        for what in ("ulog", "ulog_full_rate", "px4_logs"):
            object.__setattr__(self, what, bool(getattr(self, what)))
        object.__setattr__(self, "home", _home(self.home))
        object.__setattr__(self, "pace", float(pace))
        object.__setattr__(self, "sensors", bool(self.sensors))
        object.__setattr__(self, "keep", bool(self.keep))
        object.__setattr__(self, "mavsdk", bool(self.mavsdk))
        object.__setattr__(self, "check_every", float(self.check_every))
        if self.artifacts is not None:
            object.__setattr__(self, "artifacts", Path(self.artifacts))
        if self.gains is not None:
            from sitl.runtime.launcher import LaunchError, flight_environment_args

            try:
                flight_environment_args(self.estimator, self.sensors, self.wind, self.seed, self.gains)
            except LaunchError as exc:
                raise VehicleError(str(exc)) from None
            object.__setattr__(self, "gains", Path(self.gains))

    @property
    def stepped(self) -> bool:
        """The clock stands still except inside ``run_for`` / ``run_until`` (``speed`` None)."""
        return self.speed is None
