"""One simulated vehicle under a test's control: the stack in lockstep, a ground station, the clock.

See :mod:`sitl.api` for the two clocks (stepped, free-running) and what a
test reads. Its options are :class:`~sitl.api.options.VehicleOptions`; its
queries to the simulator and the controller go through the one zenoh request
client (:func:`controller.transport.query.ask`).

Over 500 lines: :class:`Vehicle` is the test's one object, mostly its documented methods (start, clock, queries,
MAVLink, record, teardown); its options, state, predicates and fleet are in modules of their own.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from controller.model.enums import Result
from controller.transport import wire
from controller.transport.query import Query, ask
from controller.transport.record import RecordError
from link.gcs import GroundStation, GroundStationError
from link.mission.files import DEFAULT_HOME, Home, Mission, MissionFileError, check_flyable, read_mission
from sitl import report
from sitl.api.errors import ConditionTimeout, VehicleError
from sitl.api.options import VehicleOptions
from sitl.api.predicates import describe, holds
from sitl.api.state import AIRBORNE_M, CONTROL_DT_S, TrueState
from sitl.runtime.errors import LaunchError
from sitl.runtime.flight_check import flight_over
from sitl.runtime.launcher import Stack, StackOptions, flight_environment_args

__all__ = ["Vehicle", "PendingRun", "LEASE_MS", "REQUEST_TIMEOUT_S", "QUERY_TIMEOUT_S"]

LEASE_MS = 10000  # ms, zenoh link lease of a test's stack: a starved process is not taken for a hung one
REQUEST_TIMEOUT_S = 5.0  # s the adapter waits for the controller's answer (under the ground station's 3 x 2 s)
QUERY_TIMEOUT_S = 10.0  # s for the controller or the simulator to answer a query
_counter = itertools.count(1)


class _Unanswered(VehicleError):
    """A query that ended without an answer (no queryable reached, or the link dropped meanwhile)."""


class PendingRun:
    """A :meth:`Vehicle.run_for` asked for and not waited for yet (:meth:`Vehicle.begin_run`)."""

    def __init__(self, vehicle: "Vehicle", sim_s: float, limit: float, target: int | None, query: Query | None):
        self.vehicle, self.sim_s, self.limit, self.target, self.query = vehicle, sim_s, limit, target, query

    def finish(self) -> TrueState:
        """Wait until the run is done; the vehicle's state there."""
        return self.vehicle._finish_run(self)


class Vehicle:
    """One simulated vehicle: the stack in lockstep, a ground station, the clock under the test's control.

    Starts the simulator, the controller and the MAVLink adapter with ports, a
    zenoh key prefix and a folder of its own, waits until the vehicle is ready
    (a STANDBY HEARTBEAT, a position, the controller's first state) and hands
    the test the simulator's clock. With the stepped clock (the default) it
    stands still except inside ``run_for`` and ``run_until``, so whatever the
    test sends over MAVLink in between reaches the vehicle at the same
    simulated time on every machine and the flight is the same bit for bit.
    ``close()`` (or leaving the ``with``) stops the three processes.

    Parameters
    ----------
    mission : path or Mission, optional
        A ``.waypoints`` or ``.plan`` file (or a ``link.mission_files.Mission``):
        read and checked at once; its home is the vehicle's unless ``home``
        is given; ``upload_mission()`` uploads it.
    options : VehicleOptions, optional
        All the options below in one record (:class:`~sitl.api.options.VehicleOptions`);
        keyword arguments given beside it override its fields.
    **kw
        Any field of :class:`~sitl.api.options.VehicleOptions`, by name (below).

    Other Parameters
    ----------------
    controller : str, optional
        One of ``controller_names()`` (default ``wang_su_repaired``).
    disturbance : str, optional
        The simulator's external disturbance, one of :data:`sitl.physics.disturbances.DISTURBANCE_NAMES`
        (default none; ``paper``: eqs. (59)-(60)).
    home : str or (lat, lon, alt), optional
        deg, deg, m AMSL (default: the mission's, else :data:`controller.model.home.DEFAULT_HOME`).
    speed : float, optional
        None (default): the stepped clock; N >= 0: free-running at N times the
        wall clock (0: as fast as lockstep allows), for scripts that sleep on
        the wall clock; ``run_for`` and ``run_until`` then only wait.
    pace : float
        Stepped clock: the pacing inside ``run_for`` (0, the default: as fast
        as lockstep allows; 1: real time).
    seed : int
        Seed of everything random in the simulator (sensor noise, turbulence), >= 0.
    artifacts : path, optional
        Folder for the logs, tlogs and records, kept after ``close()``
        (default: a temporary folder, removed unless ``keep``).
    keep : bool
        Keep the temporary folder.
    record_format : {"parquet", "csv"}
        Format of the full-rate record written at ``close()``.
    gcs_port, mavlink_port, mavsdk_port : int, optional
        UDP ports on 127.0.0.1: where ``gcs`` listens, where the adapter
        listens, where it also sends for MAVSDK (default: free ones).
    mavsdk : bool
        The adapter also sends to ``mavsdk_address`` (default True).
    check_every : float
        s, simulated: how often ``run_until`` looks at its predicate (default 0.5).
    ready_timeout : float
        s, wall: for the stack to start and the vehicle to be ready.
    estimator : str
        What the controller flies on, one of :data:`controller.estimation.base.ESTIMATORS`: the
        simulator's state (``truth``, :data:`~controller.estimation.base.DEFAULT_ESTIMATOR`, so a test's
        figures are the controller's alone) or the EKF on the simulated sensors (``ekf``,
        :data:`~controller.estimation.base.FLIGHT_ESTIMATOR`: ``vtol-sitl up``'s and ``fly``'s; needs
        ``sensors``).
    sensors : bool
        Simulate the sensors (PX4 SITL's noise, seeded by ``seed``; default False).
    wind : str
        Dryden turbulence (seeded by ``seed``), one of :data:`sitl.physics.wind.WIND_LEVELS`.
    gains : path, optional
        A gains file (:mod:`controller.gains_file`, what ``vtol-sitl tune``
        writes) over the controller's gains; checked before anything starts.

    Attributes
    ----------
    gcs : link.gcs.GroundStation
        A pymavlink ground station connected to the vehicle (its tlog is ``gcs_tlog``).
    events : list of controller.transport.wire.EventMsg
        Every event line of the simulator and the controller, as they come
        (what a ground station gets as STATUSTEXT).
    mission : Mission or None
        The vehicle's mission (the last one uploaded with ``upload_mission``).
    home : link.mission_files.Home
        Where the vehicle starts (deg, deg, m AMSL).
    controller, disturbance, seed, estimator, sensors, wind
        The options it was started with.
    stepped : bool
        The clock stands still between ``run_for`` calls.
    was_airborne : bool
        The vehicle has been seen more than ``AIRBORNE_M`` above home.

    Raises
    ------
    VehicleError
        A bad option, a mission that does not parse or cannot be flown, a port
        in use, a process that would not start; everything started is
        stopped first.

    Examples
    --------
    >>> from sitl.api import Vehicle, landed, spiral_mission
    >>> with Vehicle(spiral_mission()) as v:   # simulator, controller, MAVLink adapter, in lockstep
    ...     v.upload_mission()                 # over MAVLink, while the clock stands still
    ...     v.start_mission()                  # arm, MISSION_START
    ...     v.run_until(landed, sim_timeout=300)
    ...     assert max(v.figures().rms_m) < 0.05
    """

    def __init__(self, mission: str | os.PathLike | Mission | None = None, options: VehicleOptions | None = None,
                 **kw) -> None:
        self._stack: Stack | None = None
        self.gcs: GroundStation | None = None
        self._dir: Path | None = None
        self._own_dir = False
        self._closed = False
        self._events_sub = None
        self._estimate_sub = None
        self._estimate: wire.EstimatorStatusMsg | None = None
        self.events: list[wire.EventMsg] = []
        self.mission_path: Path | None = None
        self.mission: Mission | None = self._read_mission(mission)
        o = VehicleOptions(**kw) if options is None else dataclasses.replace(options, **kw) if kw else options
        self.options = o
        self.home: Home = o.home if o.home is not None else \
            self.mission.home if self.mission is not None else DEFAULT_HOME
        self.controller = o.controller
        self.estimator, self.sensors, self.wind = o.estimator, o.sensors, o.wind
        self.speed = o.speed
        self.pace = o.pace
        self.stepped = o.stepped
        self.seed = o.seed
        self.disturbance = o.disturbance
        self.record_format = o.record_format
        self.check_every = o.check_every
        self.keep = o.keep
        self._mavsdk = o.mavsdk
        self._state: TrueState | None = None
        self.was_airborne = False
        try:
            self._start(o.artifacts, o.gcs_port, o.mavlink_port, o.mavsdk_port, o.ready_timeout)
        except BaseException as exc:
            self._teardown(keep_dir=self.keep or not self._own_dir)
            if isinstance(exc, (LaunchError, GroundStationError)):
                raise VehicleError(str(exc)) from None
            raise

    # ------------------------------------------------------------ set-up
    def _read_mission(self, mission) -> Mission | None:
        if mission is None or isinstance(mission, Mission):
            m = mission
        else:
            self.mission_path = Path(mission)
            try:
                m = read_mission(self.mission_path)
            except MissionFileError as exc:
                raise VehicleError(str(exc)) from None
        if m is not None:
            try:
                check_flyable(m)
            except MissionFileError as exc:
                where = self.mission_path or "the mission"
                raise VehicleError(f"{where}: {exc}") from None
        return m

    def _start(self, artifacts, gcs_port, mavlink_port, mavsdk_port, ready_timeout) -> None:
        from controller.transport.ports import free_udp_port

        if artifacts is None:
            self._dir = Path(tempfile.mkdtemp(prefix="vtol-sitl-"))
            self._own_dir = True
        else:
            self._dir = Path(artifacts).resolve()
            try:
                self._dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise VehicleError(f"artifacts {artifacts}: cannot create it ({exc.strerror or exc})") from None
        d = self._dir
        self.gcs_port = gcs_port or free_udp_port()
        h = self.home
        ext = ".csv" if self.record_format == "csv" else ".parquet"
        # A machine loaded far beyond its cores starves processes for seconds: with zenoh's 1 s default
        # lease their links drop and come back, which the adapter reads as a restarted controller. A
        # killed process is still seen at once (its sockets close).
        lease = ["--zenoh-lease-ms", str(LEASE_MS)]
        o = self.options
        sim_env, ctl_env = flight_environment_args(self.estimator, self.sensors, self.wind, self.seed,
                                                   self.options.gains)
        self._sim_record = d / "logs" / f"sim-record{ext}"
        self._control_record = d / "logs" / f"controller-record{ext}"
        opts = StackOptions(
            vehicles=1, speed=self.pace if self.speed is None else float(self.speed),
            home=f"{h.lat!r},{h.lon!r},{h.alt!r}", gcs_port=self.gcs_port, mavsdk=self._mavsdk,
            fixed_vehicle_ports=False, log_dir=d / "logs", record=self._sim_record,
            controller_record=self._control_record, tlog=d / "vehicle.tlog", paused=self.stepped,
            flight_log=d / "flight.ulg" if o.ulog else None, px4_logs=d / "log" if o.px4_logs else None,
            utc_start=o.utc_start, ulog_full_rate=o.ulog_full_rate,
            seed=self.seed, key_prefix=f"t{os.getpid()}x{next(_counter)}v", mavlink_port=mavlink_port,
            mavsdk_port=mavsdk_port, ready_timeout=ready_timeout, lease_ms=LEASE_MS,
            sim_args=lease + (["--disturbance", self.disturbance] if self.disturbance else []) + sim_env,
            controller_args=lease + ["--controller", self.controller] + ctl_env,
            link_args=lease + ["--mission-store", str(d / "logs" / "mission.json"),
                               "--request-timeout", f"{REQUEST_TIMEOUT_S:g}"],
        )
        self.gcs = GroundStation(f"udpin:127.0.0.1:{self.gcs_port}", tlog=d / "gcs.tlog")
        self._stack = Stack(opts)
        self.ports = self._stack.ports[0]
        from controller.transport.keys import Keys

        self.keys = Keys(self.ports.vehicle)
        self._stack.start()
        events = self.events
        self._events_sub = self._stack.session.declare_subscriber(
            self.keys.event, lambda s: self._on_event(events, s))
        self._estimate_sub = self._stack.session.declare_subscriber(self.keys.estimate, self._on_estimate)
        self.gcs.wait_ready(ready_timeout, check=self._check_alive)
        self._wait_first_state(ready_timeout)
        self._refresh_state()

    def _wait_first_state(self, timeout: float) -> None:
        """Until the controller has flown the first state (the adapter may say STANDBY a moment before it)."""
        deadline = time.monotonic() + timeout
        while True:
            r = self._query(self.keys.request, wire.StatusRequest())
            if isinstance(r, wire.StatusMsg):
                return
            self._check_alive()
            if time.monotonic() > deadline:
                raise VehicleError(f"the controller has no state {timeout:g} s after the start: "
                                   f"{getattr(r, 'text', r)}")
            time.sleep(0.05)

    def _on_estimate(self, sample) -> None:
        try:
            self._estimate = wire.EstimatorStatusMsg.decode(sample.payload.to_bytes())
        except wire.WireError:
            pass

    @staticmethod
    def _on_event(events: list, sample) -> None:
        try:
            events.append(wire.EventMsg.decode(sample.payload.to_bytes()))
        except wire.WireError:
            pass

    # ------------------------------------------------------------ addresses and files
    @property
    def folder(self) -> Path:
        """The vehicle's folder: ``logs/`` (the processes' logs and records), the tlogs, the full-rate record.

        Examples
        --------
        >>> sorted(p.name for p in v.folder.iterdir())
        ['gcs.tlog', 'logs', 'vehicle.tlog']
        """
        return self._dir

    @property
    def mavsdk_address(self) -> str:
        """What to give MAVSDK's ``System.connect``: the adapter sends there too.

        Raises ``VehicleError`` for a vehicle started with ``mavsdk=False``.

        Examples
        --------
        >>> drone = mavsdk.System()
        >>> await drone.connect(system_address=v.mavsdk_address)  # "udpin://127.0.0.1:<port>"
        """
        if self.ports.mavsdk_port is None:
            raise VehicleError("this vehicle was started with mavsdk=False")
        return f"udpin://127.0.0.1:{self.ports.mavsdk_port}"

    @property
    def mavlink_address(self) -> str:
        """A pymavlink connection string for another ground station: the adapter listens there.

        Examples
        --------
        >>> from pymavlink import mavutil
        >>> m = mavutil.mavlink_connection(v.mavlink_address, source_system=254)  # "udpout:127.0.0.1:<port>"
        """
        return f"udpout:127.0.0.1:{self.ports.mavlink_port}"

    @property
    def tlog(self) -> Path:
        """The adapter's tlog: every MAVLink message it sent and received (``mavlogdump.py`` reads it)."""
        return self._dir / "vehicle.tlog"

    @property
    def gcs_tlog(self) -> Path:
        """The tlog of ``gcs``, the test's ground station."""
        return self._dir / "gcs.tlog"

    @property
    def ulog(self) -> Path:
        """The flight log of the whole run: PX4 ULog, ``flight.ulg``, readable while the vehicle flies.

        Flight Review, PlotJuggler and pyulog open it; ``vtol-sitl log`` summarises it (the Logs page).
        """
        return self._dir / "flight.ulg"

    @property
    def px4_log_paths(self) -> list[Path]:
        """With ``px4_logs``: PX4's flight logs so far (``log/YYYY-MM-DD/HH_MM_SS.ulg``), oldest first."""
        return sorted((self._dir / "log").glob("*/*.ulg"))

    @property
    def record_path(self) -> Path:
        """Where ``close()`` and ``write_record()`` write the full-rate record (``record.parquet`` or ``.csv``)."""
        return self._dir / ("record.csv" if self.record_format == "csv" else "record.parquet")

    @property
    def log_paths(self) -> list[Path]:
        """The processes' logs."""
        return sorted((self._dir / "logs").glob("*.log"))

    def artifact_paths(self) -> dict[str, list[Path]]:
        """Every artifact there is now, by kind: ``tlog``, ``record``, ``ulog`` (the flight logs), ``plots``, ``logs``.

        Returns
        -------
        dict of str to list of pathlib.Path
            What the pytest plugin lists in a failing test's report.

        Examples
        --------
        >>> v.artifact_paths()["tlog"]
        [PosixPath('/tmp/vtol-sitl-.../vehicle.tlog'), PosixPath('/tmp/vtol-sitl-.../gcs.tlog')]
        """
        d = self._dir
        return {
            "tlog": [p for p in (self.tlog, self.gcs_tlog) if p.exists()],
            "record": [p for p in (self.record_path,) if p.exists()],
            "ulog": [p for p in (self.ulog,) if p.exists()] + self.px4_log_paths,
            "plots": [p for p in (d / "path.png", d / "errors.png", d / "eso.png") if p.exists()],
            "logs": self.log_paths,
        }

    # ------------------------------------------------------------ health
    def check_alive(self) -> None:
        """Raise ``VehicleError`` naming the process (and its log) when one of the three has died.

        Examples
        --------
        >>> v.check_alive()  # simulator, controller and adapter running: nothing happens
        """
        self._check_alive()

    def _check_alive(self) -> None:
        dead = self._stack.dead() if self._stack is not None else None
        if dead is not None:
            raise VehicleError(f"{dead.why()} (log: {dead.log_path})")

    # ------------------------------------------------------------ queries
    def _ask(self, key: str, msg, wall_timeout: float) -> Query:
        """Send ``msg`` to the queryable at ``key`` (:func:`controller.transport.query.ask`); its query."""
        if self._closed:
            raise VehicleError("the vehicle is closed")
        return ask(self._stack.session, key, msg.encode(), wall_timeout + 5.0, wait=wall_timeout,
                   what=type(msg).__name__)

    def _answer(self, q: Query, on_wait: Callable[[], None] | None = None, every: float = 0.5):
        """The decoded reply of :meth:`_ask` (reading the ground station while it comes; ``on_wait()``
        every ``every`` s of wall time meanwhile)."""
        next_wait = time.monotonic() + every
        while not q.ready.wait(0.02):  # woken at once by the reply
            self._check_alive()
            now = time.monotonic()
            if now > q.deadline:
                raise VehicleError(f"{q.what}: no answer from {q.key} within the time given "
                                   f"(logs in {self._dir / 'logs'})")
            self.gcs.drain()  # keep the ground station's view (and its tlog) current meanwhile
            if on_wait is not None and now >= next_wait:
                next_wait = now + every
                on_wait()
        if q.payload is None:
            self._check_alive()
            raise _Unanswered(f"{q.what}: no answer from {q.key}")
        try:
            return wire.decode(q.payload)
        except wire.WireError as exc:
            raise VehicleError(f"{q.what}: bad answer from {q.key}: {exc}") from None

    def _query(self, key: str, msg, wall_timeout: float = QUERY_TIMEOUT_S):
        """Send ``msg`` (a request that does the same when asked twice) to ``key``; its decoded reply.

        Asked again while it goes unanswered (a link that dropped on a starved machine), up to ``wall_timeout``.
        """
        deadline = time.monotonic() + wall_timeout
        while True:
            try:
                return self._answer(self._ask(key, msg, max(deadline - time.monotonic(), 1.0)))
            except _Unanswered:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    def _clock(self, op: wire.ClockOp, steps: int = 0, wall_timeout: float = QUERY_TIMEOUT_S) -> wire.ClockReply:
        """A clock request, asked again when it went unanswered (a link that dropped on a starved machine).

        Only requests that do the same when asked twice (STATUS, PAUSE, FREE, RUN_TO) are asked again.
        """
        deadline = time.monotonic() + wall_timeout
        while True:
            try:
                return self._clock_done(self._answer(self._ask(self.keys.clock, wire.ClockRequest(op, steps),
                                                               max(deadline - time.monotonic(), 1.0))))
            except _Unanswered:
                if op == wire.ClockOp.RUN or time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    def _clock_done(self, r) -> wire.ClockReply:
        if not isinstance(r, wire.ClockReply):
            raise VehicleError(f"clock: unexpected answer {type(r).__name__}")
        if r.result != Result.ACCEPTED:
            raise VehicleError(f"clock: {r.text or Result(r.result).name}")
        self._note_state(r)
        return r

    def _note_state(self, r: wire.ClockReply) -> None:
        self._state = TrueState.from_reply(r)
        if self._state.altitude_m > AIRBORNE_M:
            self.was_airborne = True

    def _clock_now(self) -> float:
        """Simulated time now, while the clock runs (a snapshot: not noted as a look)."""
        r = self._answer(self._ask(self.keys.clock, wire.ClockRequest(wire.ClockOp.STATUS), QUERY_TIMEOUT_S))
        return float(r.t) if isinstance(r, wire.ClockReply) else math.nan

    def _refresh_state(self) -> TrueState:
        self._clock(wire.ClockOp.STATUS)
        return self._state

    # ------------------------------------------------------------ what a test reads
    @property
    def state(self) -> TrueState:
        """The simulator's true state (``TrueState``): where the clock stands, or a snapshot now when free-running.

        Examples
        --------
        >>> v.run_for(15.0)
        >>> abs(v.state.altitude_m - 5.0) < 0.05
        True
        """
        if not self.stepped or self._state is None:
            return self._refresh_state()
        return self._state

    @property
    def t(self) -> float:
        """Simulated time, s: where the clock stands (free-running: where it was at the last look)."""
        return self.state.t

    @property
    def status(self) -> wire.StatusMsg:
        """The controller's status of the last step, asked for at each read (so it shows what a ground station just did).

        A ``controller.transport.wire.StatusMsg``: ``mode``, ``armed``,
        ``mission_current``, ``mission_reached``, the reference, the ESO's
        estimates, the commanded thrust and torque.

        Examples
        --------
        >>> v.gcs.arm(check=True)
        >>> v.status.armed
        True
        """
        r = self._query(self.keys.request, wire.StatusRequest())
        if not isinstance(r, wire.StatusMsg):
            raise VehicleError(f"controller status: {getattr(r, 'text', type(r).__name__)}")
        return r

    @property
    def estimate(self) -> wire.EstimatorStatusMsg | None:
        """The estimator's last report (:class:`~controller.transport.wire.EstimatorStatusMsg`), or None.

        None while the controller flies on the truth (``estimator="truth"``) or
        before its first report. Decimated like the status: at a standing clock
        its ``t`` may be a few control periods before :attr:`state`'s.

        Examples
        --------
        >>> e = v.estimate  # Vehicle(estimator="ekf", sensors=True)
        >>> error_m = e.x[0:3] - (v.state.pos_ned - v.state.vel_ned * (v.state.t - e.t))  # at the estimate's time
        """
        return self._estimate

    @property
    def mission_items(self) -> int:
        """The number of items of the vehicle's mission (0 without one)."""
        return len(self.mission.items) if self.mission is not None else 0

    # ------------------------------------------------------------ the clock
    def run_for(self, sim_s: float, *, wall_timeout: float | None = None) -> TrueState:
        """Run ``sim_s`` seconds of simulated time, then stand the clock still again.

        Parameters
        ----------
        sim_s : float
            Simulated seconds, >= 0 (a whole number of 2 ms control periods is run).
        wall_timeout : float, optional
            Wall seconds the wait may take (default 60 + 20 x ``sim_s``).

        Returns
        -------
        TrueState
            The state where the clock stands.

        Raises
        ------
        VehicleError
            A bad ``sim_s``, a process that died, no answer within ``wall_timeout``.

        Notes
        -----
        Free-running (``speed`` given), it only waits until the clock has advanced that much.

        Examples
        --------
        >>> v.gcs.takeoff(5.0, check=True)
        >>> s = v.run_for(15.0)
        >>> s.t
        15.0
        """
        return self.begin_run(sim_s, wall_timeout=wall_timeout).finish()

    def begin_run(self, sim_s: float, *, wall_timeout: float | None = None) -> "PendingRun":
        """Ask for :meth:`run_for` without waiting: the clock request is sent now, :meth:`PendingRun.finish`
        waits for it (so several vehicles run at once: :class:`~sitl.api.fleet.Fleet`)."""
        if not (isinstance(sim_s, (int, float)) and math.isfinite(sim_s) and sim_s >= 0):
            raise VehicleError(f"run_for({sim_s!r}): simulated seconds >= 0")
        limit = 60.0 + 20.0 * sim_s if wall_timeout is None else float(wall_timeout)
        if self.stepped:
            target = self._state.seq + int(round(sim_s / CONTROL_DT_S))
            return PendingRun(self, sim_s, limit, target, self._ask(self.keys.clock,
                                                                    wire.ClockRequest(wire.ClockOp.RUN_TO, target),
                                                                    limit))
        return PendingRun(self, sim_s, limit, None, None)

    def _finish_run(self, run: "PendingRun") -> TrueState:
        if run.query is not None:  # stepped
            try:
                self._clock_done(self._answer(run.query))
            except _Unanswered:  # asked again: RUN_TO the same step does it once
                self._clock(wire.ClockOp.RUN_TO, run.target, wall_timeout=run.limit)
            return self._state
        t_end = self.t + run.sim_s
        deadline = time.monotonic() + run.limit
        while self._refresh_state().t < t_end - 1e-9:
            if time.monotonic() > deadline:
                raise VehicleError(f"run_for({run.sim_s:g}): the clock did not advance that far within "
                                   f"{run.limit:g} s")
            self.gcs.recv(0.01)
        return self._state

    def run_until(self, pred: Callable[["Vehicle"], bool], sim_timeout: float, *,
                  check_every: float | None = None, on_check: Callable[["Vehicle"], None] | None = None) -> float:
        """Run until ``pred(vehicle)`` holds, looked at every ``check_every`` s of simulated time.

        Parameters
        ----------
        pred : callable
            A function of the vehicle (``landed``, ``airborne``, ``mission_done``,
            a lambda) or of nothing. Judge ``state`` and ``status``: a predicate
            that reads MAVLink messages is judged when they happen to come.
        sim_timeout : float
            Simulated seconds to give it, >= 0.
        check_every : float, optional
            Simulated seconds between looks (default: the vehicle's, 0.5).
        on_check : callable, optional
            Called with the vehicle at every look (to log, or to act on time).

        Returns
        -------
        float
            The simulated time it held at.

        Raises
        ------
        ConditionTimeout
            It did not hold within ``sim_timeout``; the message names it.

        Examples
        --------
        >>> v.start_mission()
        >>> t = v.run_until(landed, sim_timeout=300)
        >>> v.run_until(lambda v: v.state.altitude_m > 2.0, sim_timeout=20, check_every=0.1)
        """
        every = self.check_every if check_every is None else float(check_every)
        if not (math.isfinite(sim_timeout) and sim_timeout >= 0):
            raise VehicleError(f"run_until: sim_timeout {sim_timeout!r} must be >= 0 simulated seconds")
        t0 = self.t
        t_end = t0 + sim_timeout
        while True:
            if on_check is not None:
                on_check(self)
            if holds(pred, self):
                return self.t
            left = t_end - self.t
            if left <= 1e-9:
                raise ConditionTimeout(
                    f"run_until({describe(pred)}): still false after {sim_timeout:g} s of simulated time "
                    f"(t = {t0:.3f} .. {self.t:.3f} s; logs in {self._dir / 'logs'})")
            self.run_for(min(every, left))

    def flight_over(self) -> bool:
        """Whether the mission flight is over now (:func:`sitl.runtime.flight_check.flight_over`): the last
        item reached and the vehicle down or disarmed, or disarmed down after flying."""
        st, s = self.status, self.state
        return flight_over(self.mission_items, st.mission_reached, st.armed, s.on_ground, s.altitude_m,
                           self.was_airborne)

    def run_until_flight_over(self, sim_timeout: float, *, check_every: float | None = None,
                              on_wait: Callable[["Vehicle", float], None] | None = None,
                              wall_timeout: float | None = None) -> float:
        """``run_until(flight_over, ...)`` with the clock looking by itself: it stands only where the flight is over.

        The same looks at the same steps as :meth:`run_until` with :meth:`flight_over` (every
        ``check_every`` s of simulated time from now), made by the simulator's clock
        (:class:`~controller.transport.wire.FlightCheckRequest`) instead of standing still for each:
        the flight stops at the same step. A free-running vehicle looks as :meth:`run_until` does.

        Parameters
        ----------
        sim_timeout : float
            Simulated seconds to give it, >= 0.
        check_every : float, optional
            Simulated seconds between looks (default: the vehicle's).
        on_wait : callable, optional
            ``on_wait(vehicle, t)``: called about twice a second of wall time while the clock runs, ``t``
            the simulated time then (a progress line, a wall-clock limit: it may raise), and at the end.
        wall_timeout : float, optional
            Wall seconds the run may take (default 60 + 20 x ``sim_timeout``).

        Returns
        -------
        float
            The simulated time the flight was over at.

        Raises
        ------
        ConditionTimeout
            Not over within ``sim_timeout``.
        """
        every = self.check_every if check_every is None else float(check_every)
        if not (math.isfinite(sim_timeout) and sim_timeout >= 0):
            raise VehicleError(f"run_until_flight_over: sim_timeout {sim_timeout!r} must be >= 0 simulated seconds")
        if not self.stepped:
            return self.run_until(Vehicle.flight_over, sim_timeout, check_every=every,
                                  on_check=None if on_wait is None else (lambda v: on_wait(v, v.t)))
        t0 = self.t
        if on_wait is not None:
            on_wait(self, t0)
        if self.flight_over():
            return self.t
        n_every = max(int(round(every / CONTROL_DT_S)), 1)
        final = self._state.seq + int(round(sim_timeout / CONTROL_DT_S))
        limit = 60.0 + 20.0 * sim_timeout if wall_timeout is None else float(wall_timeout)
        req = wire.FlightCheckRequest(final, n_every, self.mission_items, self.was_airborne)
        r = self._answer(self._ask(self.keys.clock, req, limit),
                         on_wait=None if on_wait is None else (lambda: on_wait(self, self._clock_now())))
        if not isinstance(r, wire.FlightCheckReply):
            raise VehicleError(f"flight check: unexpected answer {type(r).__name__}")
        if r.result != Result.ACCEPTED:
            raise VehicleError(f"flight check: {r.text or Result(r.result).name}")
        self._note_state(r)
        self.was_airborne = self.was_airborne or bool(r.airborne)
        if on_wait is not None:
            on_wait(self, self.t)
        if r.over:
            return self.t
        raise ConditionTimeout(
            f"run_until_flight_over: still not over after {sim_timeout:g} s of simulated time "
            f"(t = {t0:.3f} .. {self.t:.3f} s; logs in {self._dir / 'logs'})")

    def pause(self) -> TrueState:
        """Stand the clock still: a free-running vehicle becomes stepped; the state there.

        Examples
        --------
        >>> v = Vehicle(speed=1)     # a MAVSDK script flies it in real time ...
        >>> s = v.pause()            # ... then the test looks at a standing clock
        """
        self._clock(wire.ClockOp.PAUSE)
        self.stepped = True
        return self._state

    def resume(self) -> None:
        """Let the clock run free, at the speed the vehicle was started with (``pace`` for a stepped one).

        Examples
        --------
        >>> v.resume()
        >>> v.pause()
        """
        self._clock(wire.ClockOp.FREE)
        self.stepped = False

    # ------------------------------------------------------------ missions over MAVLink
    def upload_mission(self, mission: str | os.PathLike | Mission | None = None):
        """Upload a mission over MAVLink, as a ground station does, a ``.plan``'s fence and rally points first.

        Parameters
        ----------
        mission : path or Mission, optional
            Default: the vehicle's. Given, it becomes the vehicle's.

        Returns
        -------
        MAVLink message
            The mission's MISSION_ACK (accepted).

        Raises
        ------
        VehicleError
            No mission, a file that does not parse, or the vehicle refused it
            (the message has the MAV_MISSION_RESULT and the vehicle's STATUSTEXT).

        Examples
        --------
        >>> v.upload_mission()                              # the vehicle's own
        >>> v.upload_mission("missions/qgc-survey.plan")    # another one, fence and rally points first
        """
        m = self.mission if mission is None else self._read_mission(mission)
        if m is None:
            raise VehicleError("upload_mission: the vehicle has no mission; give one")
        if mission is not None:
            self.mission = m
        try:
            return self.gcs.upload_plan(m, check=True)[-1]  # a .plan's fence and rally points first
        except GroundStationError as exc:
            self._check_alive()
            raise VehicleError(str(exc)) from None

    def start_mission(self) -> None:
        """Arm and send MISSION_START over MAVLink, each until its COMMAND_ACK.

        Raises
        ------
        VehicleError
            Either was refused (the MAV_RESULT and the vehicle's STATUSTEXT), or not answered.

        Examples
        --------
        >>> v.upload_mission()
        >>> v.start_mission()
        >>> v.status.armed
        True
        """
        try:
            self.gcs.arm(check=True)
            self.gcs.start_mission(check=True)
        except GroundStationError as exc:
            self._check_alive()
            raise VehicleError(str(exc)) from None

    # ------------------------------------------------------------ the record
    def _flush(self) -> None:
        for key in (self.keys.clock, self.keys.request):
            r = self._query(key, wire.FlushRequest())
            if not isinstance(r, wire.Reply) or r.result != Result.ACCEPTED:
                raise VehicleError(f"record flush at {key}: {getattr(r, 'text', r)}")

    def record(self) -> dict[str, np.ndarray]:
        """The full-rate record so far: one row per 2 ms control period.

        Returns
        -------
        dict of str to numpy.ndarray
            The columns of ``sitl.report.RECORD_COLUMNS``: the true state, the
            command applied, the controller's reference, mode and estimates.

        Examples
        --------
        >>> rec = v.record()
        >>> highest_m = -rec["pos_d"].min()
        """
        if not self._closed:
            self._flush()
        try:
            return report.read_flight_record(self._sim_record, self._control_record)
        except report.ReportError as exc:
            raise VehicleError(f"record: {exc}") from None

    def figures(self, record: dict[str, np.ndarray] | None = None) -> report.Figures:
        """The figures of the flight so far: ``sitl.report.flight_figures`` of the record.

        Parameters
        ----------
        record : dict, optional
            A record from ``record()`` (default: read it now).

        Returns
        -------
        sitl.report.Figures
            ``rms_m`` (north, east, down, m), the largest error, ``items_reached``,
            ``landed``, and ``digest``, the sha256 of the record: two flights are
            the same bit for bit exactly when their digests are equal.

        Examples
        --------
        >>> fig = v.figures()
        >>> assert fig.landed and fig.items_reached == 35 and max(fig.rms_m) < 0.05
        """
        return report.flight_figures(self.record() if record is None else record, self.mission_items)

    def write_record(self, plots: bool = True) -> Path:
        """Write the record so far to ``record_path``, and with ``plots`` ``path.png``, ``errors.png``, ``eso.png``.

        Returns
        -------
        pathlib.Path
            ``record_path``.

        Examples
        --------
        >>> v.write_record(plots=True)
        PosixPath('.../record.parquet')
        """
        rec = self.record()
        report.write_record(rec, self.record_path)
        if plots and len(rec["t"]):
            table = report.flight_table(rec)
            mission = self.mission or Mission(self.home, ())
            name = self.mission_path.stem if self.mission_path else "flight"
            report.write_flight_plots(table, report.tracking_error(table)[1], mission, self._dir, name)
        return self.record_path

    def remove_process_records(self) -> None:
        """Remove the processes' own records from ``logs/`` (the full-rate record has all they hold)."""
        for p in (self._sim_record, self._control_record):
            p.unlink(missing_ok=True)

    # ------------------------------------------------------------ the end
    def _teardown(self, keep_dir: bool) -> None:
        for sub in (self._events_sub, self._estimate_sub):
            if sub is not None:
                try:
                    sub.undeclare()
                except Exception:
                    pass
        self._events_sub = self._estimate_sub = None
        try:
            if self._stack is not None:
                self._stack.stop()
        finally:
            if self.gcs is not None:
                self.gcs.close()
            if self._dir is not None and not keep_dir:
                shutil.rmtree(self._dir, ignore_errors=True)

    def close(self, *, write_record: bool | None = None, plots: bool = False) -> None:
        """Stop the processes; write the full-rate record when the folder is kept; remove a temporary folder.

        The adapter, the controller and the simulator are each sent SIGTERM,
        then SIGKILL. Closing twice does nothing.

        Parameters
        ----------
        write_record : bool, optional
            Write ``record_path`` from the processes' records (default: when
            the folder is kept: ``artifacts`` given, or ``keep``).
        plots : bool
            With the record, the PNGs too.

        Examples
        --------
        >>> v = Vehicle(artifacts="out/my-flight")
        >>> v.close(plots=True)   # out/my-flight/record.parquet, path.png, ...
        """
        if self._closed:
            return
        keep_dir = self.keep or not self._own_dir
        self._teardown(keep_dir=True)
        self._closed = True
        if write_record is None:
            write_record = keep_dir
        try:
            if write_record:
                try:
                    self.write_record(plots=plots)
                    self.remove_process_records()
                except (VehicleError, RecordError, report.ReportError):
                    pass  # nothing was recorded (a start that failed): nothing to write
        finally:
            if not keep_dir:
                shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> "Vehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = "closed" if self._closed else f"t={self._state.t:.3f} s" if self._state else "starting"
        return f"<Vehicle {self.keys.vehicle if hasattr(self, 'keys') else '?'} {where} in {self._dir}>"
