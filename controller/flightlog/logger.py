"""PX4's logger for the controller process: ULog files of the flight while it runs, and the list it serves.

The controller node hands :meth:`FlightLogger.step` each new control step (the
true state of the state message, the estimate flown on, the period's sensor
samples) and the logger writes the topics of :mod:`controller.flightlog.topics`
that are due (each at its interval, on a grid of the step times; at
``full_rate`` every step), ``vehicle_status`` when the pilot's status moved
(its ``log_version``) and at least twice a second, the sensors' topics when a
new sample came. The setpoints and the vehicle's status come from the pilot
(``log_setpoint()``, ``log_status()``), the estimate's validity, accuracy
and flags from the estimator's ``health()``, the EKF's test ratios from its
``summary()``. Battery samples arrive on their own zenoh key: each is logged
:data:`BATTERY_LAG_US` after its own time, at the first step then, so where it
lands in the file does not depend on when it arrived. Events (every
STATUSTEXT the controller says, and the simulator's and the link's) are logged
strings and parameter changes ``P`` messages, at the simulated time of the last
step (in a stepped run the clock stands while they come).

Records go to a pending buffer, written to the OS (``os.write``) every
:data:`FLUSH_S` of simulated time (or when it fills, on :meth:`flush` and when
a file closes): a killed process leaves its files readable up to their last
tenth of a second.

Files, as PX4's logger makes them:

- ``flight_path``: one log of the whole run, from the first step to the end,
  whatever ``SDLOG_MODE`` says (PX4's ``logger on``; ``vtol-sitl fly`` and
  :class:`sitl.api.Vehicle` write ``flight.ulg`` so);
- ``log_dir``: PX4's layout, ``log_dir/YYYY-MM-DD/HH_MM_SS.ulg`` named by the
  UTC time the log starts (``_1``, ``_2`` ... after a name already taken: a
  stepped run may arm twice within a second), started and stopped as
  ``SDLOG_MODE`` says (:class:`~controller.flightlog.px4.SdlogMode`, read at
  the first step as PX4 reads it at boot): by default from arming to
  disarming, closed at the disarming step.

UTC: ``utc_start_us`` is the UTC time of simulated time 0, so a log's UTC
times (its name, ``vehicle_gps_position.time_utc_usec``, the listing's
``time_utc``) follow the simulated clock; ``vtol-sitl up`` gives the wall
clock at start, a stepped run a fixed epoch (the same flight, the same bytes).

:meth:`entries`, :meth:`read` and :meth:`erase` serve the MAVLink log protocol
(LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_ERASE, through the link's request to
this process) from :class:`~controller.flightlog.store.LogStore`. What each
topic is made of is :mod:`controller.flightlog.writers`.
"""

from __future__ import annotations

import collections
import logging
import platform
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from controller.flightlog import ulog
from controller.flightlog.px4 import NAV_STATE, SdlogMode
from controller.flightlog.records import BUFFER_BYTES, ORDER, STEP_BYTES_MAX, Records
from controller.flightlog.store import MAX_READ, LogEntry, LogError, LogStore, log_name, utc_from_text
from controller.flightlog.writers import BATTERY_LAG_US, TRUTH_NAV, TopicWriters
from controller.flightlog.topics import BY_NAME
from controller.math.geodesy import Home
from controller.model.home import DEFAULT_HOME
from controller.model.enums import StatusFlag
from controller.model.identity import PX4_VERSION, project_version, software_hash, sw_version

__all__ = ["FlightLogger", "LoggerConfig", "LogEntry", "LogError", "FLUSH_S", "BATTERY_LAG_US", "MAX_READ",
           "utc_from_text", "log_name"]  # (the log folder's names re-exported from controller.flightlog.store)

log = logging.getLogger("controller.flightlog")

FLUSH_S = 0.1  # s, simulated: the pending records go to the OS at least this often
STATUS_EVERY_US = 500_000  # us: vehicle_status at least this often (PX4's commander publishes it at 2 Hz)
_FLUSH_US = int(FLUSH_S * 1e6)
_VARIANTS = {"paper": 0, "repaired": 1}
_ROOM = BUFFER_BYTES - STEP_BYTES_MAX  # pending bytes past which a step writes them out first


@dataclass(frozen=True)
class LoggerConfig:
    """Where and how the logger writes (module docstring)."""

    flight_path: Path | None = None
    log_dir: Path | None = None
    utc_start_us: int = 0  # UTC (us) at simulated time 0
    full_rate: bool = False  # every topic every step (500 Hz) instead of PX4's intervals
    law: str = ""  # the controller's name (the info key vtol_law)
    estimator: str = "truth"
    home: tuple[float, float, float] = DEFAULT_HOME  # deg, deg, m AMSL: the local frame's origin
    profile: bool = False  # time each step's logging (benchmarks/bench_ulog.py): said at close

    def home_position(self) -> Home:
        return Home(*self.home)


class _Group:
    """Topics logged at one interval: when next, and who writes them."""

    __slots__ = ("due", "interval", "writers")

    def __init__(self, interval_us: int, writers: list) -> None:
        self.due = 0
        self.interval = interval_us
        self.writers = writers


class FlightLogger(TopicWriters):
    """The controller process's logger (module docstring).

    Parameters
    ----------
    config : LoggerConfig
    pilot
        ``log_version``, ``log_status()``, ``log_setpoint()``, ``params()``, ``param_types()``
        (:class:`controller.autopilot.manager.Autopilot`).
    estimator
        What the pilot flies on: its ``health()`` gives the estimate's validity and accuracy; one with
        ``summary()`` too (the EKF) fills the estimator's topics.
    home : controller.math.geodesy.Home
    nominal : controller.model.vehicle.VehicleModel
        The law's model.
    variant : str
        The law's variant ("paper", "repaired"; "" for none).
    """

    def __init__(self, config: LoggerConfig, pilot, estimator, home, nominal, variant: str = "") -> None:
        if config.flight_path is None and config.log_dir is None:
            raise ValueError("the logger needs a flight log path or a log folder")
        self.config = config
        self.pilot = pilot
        self.estimator = estimator
        self._summary: Callable | None = getattr(estimator, "summary", None)
        self._health: Callable | None = getattr(estimator, "health", None)
        self.records = Records(home, nominal)
        self._variant = _VARIANTS.get(variant, 255)
        self._lock = threading.Lock()
        self._files: list[ulog.ULogFile] = []  # open, in the order opened
        self._closed_at_disarm: set[int] = set()  # id() of the open files a disarm closes
        self._known: dict[str, int] = {}  # name -> UTC start (s) of the logs written by this process
        self._flight_file: ulog.ULogFile | None = None
        self.store = LogStore(config.log_dir, config.flight_path, config.utc_start_us // 1_000_000)
        self._dead = False
        self._t_us = 0  # the last step's
        self._t0_us: int | None = None
        self._prev = None  # the previous step's true state (the disturbances' finite difference)
        self._prev_us = 0
        self._version = -1
        self._status_due = 0
        self._status: tuple | None = None
        self._status_us = -1  # when vehicle_status was last logged
        self._battery_warning = 0
        self._armed_us = 0
        self._takeoff_us = 0
        self._nav_us = 0
        self._gcs_lost_count = 0
        self._sdlog = SdlogMode.WHILE_ARMED
        self._boot_session_done = False
        self._first_arm_done = False
        self._flush_due = 0
        self._imu_us = 0
        self._battery: collections.deque = collections.deque(maxlen=256)
        self._battery_due = 0
        self._gps_due = self._baro_due = self._mag_due = 0
        self._mav_type = 2
        self._int_params: dict[str, bool] = {}
        self._sp_us = -1
        self._sp: tuple | None = None
        self._summary_us = -1
        self._sum: dict | None = None
        self._health_us = -1
        self._h = None
        self._nav = TRUTH_NAV
        iv = (lambda name: 1 if config.full_rate else max(BY_NAME[name].interval_ms * 1000, 1))
        self._intervals = {name: iv(name) for name in ORDER}
        by_interval: dict[int, list] = {}
        for name, fn in (("vehicle_local_position", self._w_local_position),
                         ("vehicle_local_position_setpoint", self._w_local_position_setpoint),
                         ("vehicle_attitude", self._w_attitude), ("vehicle_attitude_setpoint", self._w_attitude_setpoint),
                         ("vehicle_angular_velocity", self._w_angular_velocity),
                         ("vehicle_rates_setpoint", self._w_rates_setpoint),
                         ("vehicle_thrust_setpoint", self._w_thrust_torque), ("actuator_motors", self._w_motors),
                         ("vehicle_global_position", self._w_global_position),
                         ("estimator_status", self._w_estimator),
                         ("vehicle_local_position_groundtruth", self._w_local_position_truth),
                         ("vehicle_attitude_groundtruth", self._w_attitude_truth),
                         ("vehicle_angular_velocity_groundtruth", self._w_angular_velocity_truth),
                         ("vehicle_global_position_groundtruth", self._w_global_position_truth),
                         ("vtol_disturbance", self._w_disturbance), ("vtol_control_law", self._w_control_law)):
            by_interval.setdefault(self._intervals[name], []).append(fn)
        self._groups = [_Group(k, v) for k, v in sorted(by_interval.items())]
        self._next_due = 0
        self.cost_ns = 0  # with config.profile: the time spent in step() (wall, and this thread's CPU), and how many steps
        self.cost_cpu_ns = 0
        self.cost_steps = 0
        if not config.profile:
            self.step = self._step  # the step itself, untimed (one call less on the control thread)

    # ------------------------------------------------------------------ the step (control thread)
    def step(self, t: float, x, est, meas, on_ground: bool) -> None:
        """One new control step at ``t`` (s): ``x`` the true state, ``est`` the estimate (16 each), ``meas`` the
        period's sensor block or None. ``x`` must not change after the call (the node's is a view of its
        payload): it is the next step's previous state."""
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        self._step(t, x, est, meas, on_ground)
        self.cost_ns += time.perf_counter_ns() - t0
        self.cost_cpu_ns += time.thread_time_ns() - c0
        self.cost_steps += 1

    def _step(self, t: float, x, est, meas, on_ground: bool) -> None:
        t_us = int(t * 1e6 + 0.5)
        lock = self._lock
        lock.acquire()
        try:
            if self._dead or t_us <= self._t_us and self._t0_us is not None:
                return  # not after the last step (a re-initialised controller): the topics' times only go forward
            self._t_us = t_us
            if self.records.pos > _ROOM:
                self._flush_locked()
            if self._t0_us is None:
                self._boot(t_us)
            closing = None
            if self.pilot.log_version != self._version or t_us >= self._status_due:
                closing = self._status_step(t_us, on_ground)
            if self._files:
                if t_us >= self._next_due:
                    self._periodic(t_us, x, est)
                if meas is not None:
                    self._sensors(t_us, meas)
                if self._battery:
                    self._battery_step(t_us)
            self._prev, self._prev_us = x, t_us
            if closing or t_us >= self._flush_due:
                self._flush_locked()
                self._flush_due = t_us + _FLUSH_US
                if closing:
                    for f in closing:
                        self._close_file(f)
        except Exception:
            log.exception("the flight log stopped at t=%.3f s (the flight goes on)", t)
            self._dead = True
            self._close_all()
        finally:
            lock.release()

    def _periodic(self, t_us: int, x, est) -> None:
        xs = x.tolist()
        nd = 1 << 62
        for g in self._groups:
            if t_us >= g.due:
                for w in g.writers:
                    w(t_us, xs, est)
                g.due = t_us + g.interval
            if g.due < nd:
                nd = g.due
        self._next_due = nd

    # ------------------------------------------------------------------ status and sessions
    def _status_step(self, t_us: int, on_ground: bool) -> list | None:
        """vehicle_status when it moved (or is due); opens and closes the logs arming and disarming start and
        stop. Returns the files to close after this step."""
        pilot = self.pilot
        self._version = pilot.log_version
        mode, armed, failsafe, flags = pilot.log_status()
        nav = NAV_STATE[mode]
        gcs_lost = bool(flags & StatusFlag.DATA_LINK_LOST)
        old = self._status
        closing = None
        if old is None or old[0] != nav:
            self._nav_us = t_us
        if armed and not on_ground and not self._takeoff_us:
            self._takeoff_us = t_us
        if old is None or old[1] != armed:
            if armed:
                self._armed_us, self._takeoff_us = t_us, 0
                self._on_arm(t_us)
            elif old is not None:
                closing = [f for f in self._files if id(f) in self._closed_at_disarm]
        if gcs_lost and (old is None or not old[3]):
            self._gcs_lost_count += 1
        new = (nav, armed, failsafe, gcs_lost)
        if new != old or t_us >= self._status_due:
            self._status = new
            self._status_due = t_us + STATUS_EVERY_US
            self._status_us = t_us
            if self._files:
                self.records.put_vehicle_status(t_us, self._armed_us, self._takeoff_us, armed, nav, self._nav_us,
                                                failsafe, gcs_lost, self._gcs_lost_count, self._mav_type)
        self._battery_warning = 2 if flags & StatusFlag.BATTERY_CRITICAL else 1 if flags & StatusFlag.BATTERY_LOW else 0
        return closing

    def _boot(self, t_us: int) -> None:
        self._t0_us = t_us
        self.records.ref_us = t_us
        params = self._params()
        self._sdlog = int(params.get("SDLOG_MODE", SdlogMode.WHILE_ARMED))
        if self.config.flight_path is not None:
            self._flight_file = self._open(Path(self.config.flight_path), t_us, close_at_disarm=False)
        if self.config.log_dir is not None and self._sdlog in (SdlogMode.BOOT_UNTIL_DISARM,
                                                                 SdlogMode.BOOT_UNTIL_SHUTDOWN):
            self._open_sdlog(t_us, close_at_disarm=self._sdlog == SdlogMode.BOOT_UNTIL_DISARM)

    def _on_arm(self, t_us: int) -> None:
        if self.config.log_dir is None:
            return
        mode = self._sdlog
        sdlog_open = any(f is not self._flight_file for f in self._files)
        if sdlog_open:
            return  # a log from boot, or from the first arming, goes on
        if mode in (SdlogMode.WHILE_ARMED, SdlogMode.AUX1, SdlogMode.BOOT_UNTIL_DISARM):
            self._open_sdlog(t_us, close_at_disarm=True)
        elif mode == SdlogMode.FIRST_ARM_UNTIL_SHUTDOWN and not self._first_arm_done:
            self._open_sdlog(t_us, close_at_disarm=False)
        self._first_arm_done = True

    def _open_sdlog(self, t_us: int, close_at_disarm: bool) -> None:
        base = log_name(self.config.utc_start_us + t_us)
        name, k = base, 0
        root = Path(self.config.log_dir)
        while (root / name).exists() or name in self._known:
            k += 1
            name = base[:-4] + f"_{k}.ulg"
        self._open(root / name, t_us, close_at_disarm, name)

    def _open(self, path: Path, t_us: int, close_at_disarm: bool, name: str | None = None) -> ulog.ULogFile:
        self._flush_locked()  # what is pending belongs to the files already open
        utc_s = (self.config.utc_start_us + t_us) // 1_000_000
        f = ulog.ULogFile(path, self._definitions(t_us), t_us, utc_s)
        self._files.append(f)
        if close_at_disarm:
            self._closed_at_disarm.add(id(f))
        self._known[name or path.name] = utc_s
        for g in self._groups:  # every topic starts the new file at this step
            g.due = t_us
        self._next_due = t_us
        self._status, self._status_due = None, t_us
        self._battery_due = self._gps_due = self._baro_due = self._mag_due = 0
        return f

    def _close_file(self, f: ulog.ULogFile) -> None:
        f.close()
        self._files = [g for g in self._files if g is not f]
        self._closed_at_disarm.discard(id(f))

    def _close_all(self) -> None:
        for f in list(self._files):
            try:
                f.close()
            except OSError:
                pass
        self._files = []

    def _params(self) -> dict[str, float]:
        try:
            table = dict(self.pilot.params())
            self._int_params = dict(self.pilot.param_types())
        except Exception:  # a pilot without parameters
            table = {}
        self._mav_type = int(table.get("MAV_TYPE", self._mav_type))
        self.records.thr_hover = float(table.get("MPC_THR_HOVER", self.records.thr_hover))
        return table

    def _definitions(self, t_us: int) -> bytes:
        """Header, flag bits, formats, info, parameters and the subscriptions of a new file starting at ``t_us``."""
        c = self.config
        parts = [ulog.header(t_us), ulog.flag_bits()]
        parts += [ulog.format_message(BY_NAME[name].format) for name in ORDER]
        info = [("sys_name", "PX4", "char"), ("ver_hw", "PX4_SITL", "char"),
                ("ver_sw", software_hash().hex(), "char"), ("ver_sw_release", sw_version(*PX4_VERSION), "uint32_t"),
                ("sys_os_name", platform.system() or "Linux", "char"), ("sys_toolchain", "CPython", "char"),
                ("sys_toolchain_ver", platform.python_version(), "char"),
                # 2: PX4's data format since the GNSS fields are in degrees (latitude_deg ...): what Flight Review
                # reads to find vehicle_gps_position's position
                ("ver_data_format", 2, "uint32_t"),
                ("time_ref_utc", 0, "int32_t"), ("vtol_version", "%d.%d.%d" % project_version(), "char"),
                ("vtol_law", c.law or type(getattr(self.pilot, "controller", self.pilot)).__name__, "char"),
                ("vtol_estimator", c.estimator, "char")]
        parts += [ulog.info_message(k, v, t) for k, v, t in info]
        parts += [ulog.param_message(n, v, self._int_params.get(n, False)) for n, v in self._params().items()]
        parts += [ulog.subscription_message(mid, 0, name) for mid, name in enumerate(ORDER)]
        return b"".join(parts)

    # ------------------------------------------------------------------ strings and parameters (any thread)
    def event(self, severity: int, text: str) -> None:
        """A logged string (a STATUSTEXT) at the last step's time."""
        with self._lock:
            if self._files and not self._dead:
                if not self.records.room():
                    self._flush_locked()
                self.records.raw(ulog.logging_message(severity, self._t_us, text))

    def param_changed(self, name: str, value: float) -> None:
        """A parameter set (``P`` in the data section, at the last step's time)."""
        with self._lock:
            if name == "MPC_THR_HOVER":
                self.records.thr_hover = float(value)
            if self._files and not self._dead:
                if not self.records.room():
                    self._flush_locked()
                self.records.raw(ulog.param_message(name, value, self._int_params.get(name, False)))

    # ------------------------------------------------------------------ files
    def _flush_locked(self) -> None:
        rec = self.records
        if rec.pos:
            view = memoryview(rec.buf)[:rec.pos]
            for f in self._files:
                f.write(view)
            view.release()
            rec.pos = 0

    def flush(self) -> None:
        """Write what is pending to the OS."""
        with self._lock:
            self._flush_locked()

    def close(self) -> None:
        """The last vehicle_status at the last step, everything written, every file closed."""
        with self._lock:
            if self._files and not self._dead and self._status is not None:
                try:
                    mode, armed, failsafe, flags = self.pilot.log_status()
                    if self._status_us != self._t_us:  # not written at this step yet
                        self.records.put_vehicle_status(
                            self._t_us, self._armed_us, self._takeoff_us, armed, NAV_STATE[mode], self._nav_us,
                            failsafe, bool(flags & StatusFlag.DATA_LINK_LOST), self._gcs_lost_count, self._mav_type)
                except Exception:
                    log.exception("last vehicle_status not logged")
            self._flush_locked()
            self._close_all()
        if self.config.profile and self.cost_steps:
            log.warning("flight log: %d steps, %.2f us per step, %.2f us CPU", self.cost_steps,
                        self.cost_ns / self.cost_steps / 1e3, self.cost_cpu_ns / self.cost_steps / 1e3)

    @property
    def files(self) -> list[Path]:
        """The files open now."""
        with self._lock:
            return [f.path for f in self._files]

    # ------------------------------------------------------------------ serving (any thread)
    def entries(self) -> list[LogEntry]:
        """Every log there is, oldest first (:class:`~controller.flightlog.store.LogStore`); what is pending is
        written first."""
        with self._lock:
            self._flush_locked()
            return self.store.entries(self._known)

    def read(self, name: str, offset: int, count: int) -> bytes:
        """Up to ``count`` (at most :data:`~controller.flightlog.store.MAX_READ`) bytes of log ``name`` from
        ``offset``; b"" past its end. Raises :class:`~controller.flightlog.store.LogError` for a name not listed."""
        with self._lock:
            self._flush_locked()
            known = dict(self._known)
        return self.store.read(name, offset, count, known)

    def erase(self) -> int:
        """Remove every closed log of the log folder; how many."""
        with self._lock:
            return self.store.erase({f.path for f in self._files}, self._known)
