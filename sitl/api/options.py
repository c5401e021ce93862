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

from link.mission.files import Home, MissionFileError
from sitl.api.errors import VehicleError

__all__ = ["VehicleOptions", "controller_names", "READY_TIMEOUT_S", "DISTURBANCES", "RECORD_FORMATS"]

READY_TIMEOUT_S = 180.0  # s for the stack and a ready vehicle (numba compiles every kernel on a fresh install)
DISTURBANCES = ("none", "paper")
RECORD_FORMATS = ("parquet", "csv")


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
    disturbance : {"none", "paper"}, optional
        The simulator's external disturbance (default: none, the simulator's own default).
    home : str or (lat, lon, alt) or Home, optional
        deg, deg, m AMSL (default: the mission's, else 47.397742, 8.545594, 488).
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
    estimator : {"truth", "ekf"}
        What the controller flies on: the simulator's state (the default, so
        a test's figures are the controller's alone) or the EKF on the
        simulated sensors (``vtol-sitl up``'s and ``fly``'s default; needs
        ``sensors``).
    sensors : bool
        Simulate the sensors (PX4 SITL's noise, seeded by ``seed``; default False).
    wind : {"none", "light", "moderate", "severe"}
        Dryden turbulence (seeded by ``seed``).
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
    estimator: str = "truth"
    sensors: bool = False
    wind: str = "none"

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller", self.controller or "wang_su_repaired")
        if self.controller not in (names := controller_names()):
            raise VehicleError(f"controller {self.controller!r}: no such controller (one of {', '.join(names)})")
        if self.disturbance is not None and self.disturbance not in DISTURBANCES:
            raise VehicleError(f"disturbance {self.disturbance!r}: one of {', '.join(DISTURBANCES)}")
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
        if self.estimator not in ("ekf", "truth") or self.wind not in ("none", "light", "moderate", "severe"):
            raise VehicleError(f"estimator {self.estimator!r} (ekf, truth), wind {self.wind!r} "
                               "(none, light, moderate, severe)")
        if self.estimator == "ekf" and not self.sensors:
            raise VehicleError("estimator 'ekf' flies on the sensors: sensors=True, or estimator='truth'")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise VehicleError(f"seed {self.seed!r}: an integer >= 0")
        object.__setattr__(self, "home", _home(self.home))
        object.__setattr__(self, "pace", float(pace))
        object.__setattr__(self, "sensors", bool(self.sensors))
        object.__setattr__(self, "keep", bool(self.keep))
        object.__setattr__(self, "mavsdk", bool(self.mavsdk))
        object.__setattr__(self, "check_every", float(self.check_every))
        if self.artifacts is not None:
            object.__setattr__(self, "artifacts", Path(self.artifacts))

    @property
    def stepped(self) -> bool:
        """The clock stands still except inside ``run_for`` / ``run_until`` (``speed`` None)."""
        return self.speed is None
