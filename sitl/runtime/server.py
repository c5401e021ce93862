"""The simulator process: plant, actuators, disturbances and the clock, in lockstep over zenoh.

``python -m sitl`` (see :func:`main`). The scheduler is
:class:`sitl.runtime.lockstep.Lockstep`; this module gives it a zenoh transport
(:class:`ZenohPeer`), announces the simulator (liveliness token
``Keys.alive("sim")``), publishes ``SimStatusMsg`` about twice a second of
wall time and every hold/resume notice as an ``EventMsg`` (and on stderr),
and optionally records every control period (``--record``: Parquet, or CSV
for a ``.csv`` path; :mod:`controller.transport.record`).

Clock control (``Keys.clock``, a queryable): a
:class:`~controller.transport.wire.ClockRequest` runs the lockstep gate
(:mod:`sitl.runtime.lockstep`): RUN ``n`` steps (or RUN_TO step ``n``) and
stand still (answered when the clock stands, with the true state there),
PAUSE, FREE, STATUS; a
:class:`~controller.transport.wire.FlushRequest` writes the record so far.
``--paused`` starts with the clock standing at the first state (answered by
the controller, so it has the vehicle's state), which is how a run that
uploads and arms over MAVLink first starts at a fixed simulated time. While
the clock stands the decimated telemetry carries the state it stands at and
``SimStatusMsg`` says PAUSED. ``--seed`` is the seed every random draw of
the simulator comes from.

Parameters and failures (``Keys.sim_params``, a queryable): the simulator's
own parameter tables (the battery's, ``SYS_FAILURE_EN``) answer
``ParamRequest`` as the controller's answer theirs, and a
:class:`~controller.transport.wire.FailureRequest` (MAV_CMD_INJECT_FAILURE) is
checked and answered at once, then takes effect before the next control
period is integrated (:mod:`sitl.sensors.failures`), said in an ``EventMsg``
with the simulated time and step.

Receive path (measured, ``benchmarks/README.md``): the command subscriber's
FIFO channel, polled with ``try_recv()`` + ``sched_yield()`` for up to
``spin`` (1 ms: the reply normally comes within 0.2 ms, and not sleeping
keeps the core and its caches, ~20% faster), then read with a blocking
``recv()`` in the scheduler's thread; a watchdog thread wakes that with a
session-local empty sample when the scheduler's wall-clock deadline passes,
and the liveliness callback does the same when the controller's token comes
or goes. The alternative, a callback feeding a ``queue.SimpleQueue``
(``receive="queue"``), costs one more thread hand-off per step.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import queue
import signal
import sys
import threading
import time
from typing import Callable
from pathlib import Path


from controller.transport.record import RecordWriter
from controller.transport import wire
from controller.transport.affinity import add_cpu_argument, pin
from controller.transport.bus import LivelinessWatch, add_bus_arguments, bus_config_from_args, open_session
from controller.transport.keys import Keys
from controller.model.enums import Result, Severity, SimState
from controller.model.state import THRUST
from controller.params import param_table, with_param
from sitl.physics.battery import UPDATE_S, Battery, BatterySettings
from sitl.sensors.failures import Failures, FailureSettings
from sitl.runtime.environment import add_environment_arguments, environment_from_args
from sitl.runtime.lockstep import Lockstep, LockstepConfig

__all__ = ["ZenohPeer", "Recorder", "RECORD_HEADER", "RECORD_COLUMNS", "write_flightlog_csv", "SimServer",
           "build_plant", "main"]

log = logging.getLogger("sitl.runtime.server")


class ZenohPeer:
    """The :class:`sitl.runtime.lockstep.Peer` over zenoh for vehicle ``keys``."""

    def __init__(self, session, keys: Keys, receive: str = "recv", watchdog_period: float = 0.02,
                 spin: float = 0.001) -> None:
        import zenoh

        if receive not in ("recv", "queue"):
            raise ValueError("receive must be 'recv' or 'queue'")
        self._zenoh = zenoh
        self.session = session
        self.keys = keys
        self.mode = receive
        self._pub = session.declare_publisher(keys.state, express=True)
        # The ground link reads a decimated copy, so a third process costs the lockstep nothing.
        self._telemetry = session.declare_publisher(keys.telemetry)
        self._telemetry_period = 0.01  # s of wall time (100 Hz at most)
        self._telemetry_next = 0.0
        self._closed = False
        self._deadline = 0.0
        self._local = zenoh.Locality.SESSION_LOCAL
        # s: poll for the reply (yielding the CPU) this long before blocking: the reply comes within
        # ~0.2 ms, and not sleeping keeps the core and its caches (measured ~20% faster)
        self.spin = float(spin)
        if receive == "recv":
            self._sub = session.declare_subscriber(keys.command, zenoh.handlers.FifoChannel(256))
            self._recv = self._sub.recv
            self._try_recv = self._sub.try_recv
            self._watchdog = threading.Thread(target=self._watch, args=(watchdog_period,),
                                              name="lockstep-watchdog", daemon=True)
            self._watchdog.start()
        else:
            self._q: queue.SimpleQueue = queue.SimpleQueue()
            put = self._q.put
            self._sub = session.declare_subscriber(keys.command, lambda s: put(s.payload.to_bytes()))
        self.controller = LivelinessWatch(session, keys.alive("controller"), lambda present: self.wake())

    # -- Peer protocol ---------------------------------------------------
    @property
    def peer_present(self) -> bool:
        return self.controller.present

    def publish_telemetry(self, payload: bytes) -> None:
        """Give the ground link this state now (the clock stands at it), whatever the decimation."""
        self._telemetry_next = time.perf_counter() + self._telemetry_period
        try:
            self._telemetry.put(payload)
        except Exception:
            pass

    def publish_state(self, payload: bytes) -> None:
        self._pub.put(payload)
        now = time.perf_counter()
        if now >= self._telemetry_next:
            self._telemetry_next = now + self._telemetry_period
            self._telemetry.put(payload)

    def receive(self, timeout: float) -> bytes | None:
        if self.mode == "queue":
            try:
                return self._q.get(timeout=max(timeout, 0.0)) or None
            except queue.Empty:
                return None
        if self.spin > 0:
            clock = time.perf_counter
            end = clock() + min(self.spin, timeout)
            try_recv = self._try_recv
            yield_ = os.sched_yield
            while True:
                sample = try_recv()
                if sample is not None:
                    return sample.payload.to_bytes() or None
                if clock() > end:
                    break
                yield_()
        self._deadline = time.perf_counter() + timeout
        try:
            sample = self._recv()
        except Exception:  # subscriber closed
            self._deadline = 0.0
            return None
        self._deadline = 0.0
        return sample.payload.to_bytes() or None  # an empty payload is a wake-up

    def wake(self) -> None:
        if self._closed:
            return
        if self.mode == "queue":
            self._q.put(b"")
            return
        try:
            self.session.put(self.keys.command, b"", allowed_destination=self._local)
        except Exception:
            pass

    # --------------------------------------------------------------------
    def _watch(self, period: float) -> None:
        while not self._closed:
            time.sleep(period)
            d = self._deadline
            if d and time.perf_counter() > d:
                self._deadline = 0.0
                self.wake()

    def close(self) -> None:
        self.wake()
        self._closed = True
        self.controller.close()
        for obj in (self._sub, self._pub):
            try:
                obj.undeclare()
            except Exception:
                pass


# ----------------------------------------------------------------------
# Recording
# ----------------------------------------------------------------------
RECORD_COLUMNS = (["seq", "t"] + [f"x{i}" for i in range(16)]
                  + ["thrust_d", "torque_d_x", "torque_d_y", "torque_d_z"])
RECORD_HEADER = ",".join(RECORD_COLUMNS) + "\n"


def _row(seq, t, x, thrust, torque) -> str:
    # repr() is the shortest string that reads back as the same float: equal files <=> equal numbers
    return (f"{int(seq)},{float(t)!r}," + ",".join(map(repr, x))
            + f",{float(thrust)!r},{float(torque[0])!r},{float(torque[1])!r},{float(torque[2])!r}\n")


def _expand(item) -> list[float]:
    seq, t, x, thrust, torque = item
    return [seq, t, *x.tolist(), thrust, *torque]


class Recorder:
    """Every control period: the published state and the applied command (exact floats), Parquet or CSV.

    Rows are kept as they come and written by :class:`controller.transport.record.RecordWriter`
    (columns :data:`RECORD_COLUMNS`; a ``.csv`` path gives CSV with
    :data:`RECORD_HEADER`, anything else Parquet).
    """

    def __init__(self, path: str | Path, spill_rows: int | None = None) -> None:
        self.path = Path(path)
        kw = {} if spill_rows is None else {"spill_rows": spill_rows}
        self.writer = RecordWriter(self.path, RECORD_COLUMNS, _expand, ints=("seq",), **kw)
        self._append = self.writer.append

    def __call__(self, seq, t, x, on_ground, thrust, torque) -> None:
        self._append((seq, t, x, thrust, torque))

    def flush(self) -> int:
        """Write the rows so far; the rows written in all."""
        return self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def write_flightlog_csv(flight_log, path: str | Path) -> None:
    """The same CSV as :class:`Recorder`, from a :class:`sitl.runtime.inprocess.FlightLog`."""
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(RECORD_HEADER)
        for k in range(flight_log.t.shape[0]):
            f.write(_row(k, float(flight_log.t[k]), flight_log.x[k].tolist(), float(flight_log.thrust_d[k]),
                         flight_log.torque_d[k].tolist()))


# ----------------------------------------------------------------------
# The simulator
# ----------------------------------------------------------------------
def build_plant(scenario=None, *, disturbance: str = "none", ground: bool = True,
                plant_dt: float = 0.001, wind=None, drag=None, home_alt: float = 488.0, seed: int = 0):
    """The plant of ``scenario`` (a :class:`controller.scenario.Scenario`), or a default one.

    Without a scenario: the default :class:`VehicleModel`, at rest on the
    ground at the origin, ``disturbance`` "none" or "paper". With an active
    ``wind`` (:class:`sitl.physics.wind.WindParams`) the disturbance also
    carries the drag of the wind (:class:`sitl.physics.disturbances.WindDisturbance`,
    ``drag`` its coefficients, ``home_alt`` m AMSL for the air density).
    ``seed``: the seed of the plant's own random draws, kept as ``plant.rng``
    (a :class:`numpy.random.Generator`; the shipped disturbances draw none:
    sensors and turbulence draw from :class:`sitl.sensors.noise.NoiseBank`).
    """
    import numpy as np

    from controller.model.vehicle import VehicleModel
    from sitl.physics.disturbances import NoDisturbance, PaperDisturbance, WindDisturbance, from_spec
    from sitl.physics.ground import Ground
    from sitl.physics.plant import Plant
    from sitl.physics.wind import DragParams

    if scenario is not None:
        model, dist = scenario.vehicle, from_spec(scenario.disturbance)
    else:
        model, dist = VehicleModel(), {"none": NoDisturbance, "paper": PaperDisturbance}[disturbance]()
    if wind is not None and wind.active:
        dist = WindDisturbance(dist, drag if drag is not None else DragParams(), model.mass, home_alt)
    if scenario is not None:
        plant = Plant.from_scenario(scenario, disturbance=dist)
    else:
        plant = Plant(model, disturbance=dist, ground=Ground() if ground else None, dt=plant_dt)
    plant.seed = int(seed)
    plant.rng = np.random.default_rng(int(seed))
    return plant


class SimServer:
    """One simulated vehicle on a zenoh session (module docstring)."""

    def __init__(self, session, keys: Keys, plant, config: LockstepConfig, *,
                 record: str | Path | None = None, receive: str = "recv", quiet: bool = False,
                 spin: float = 0.001, battery: BatterySettings | None = BatterySettings(),
                 paused: bool = False, seed: int = 0) -> None:
        self.session = session
        self.seed = int(seed)
        self.keys = keys
        self.quiet = quiet
        self._event_pub = session.declare_publisher(keys.event)
        self._sim_pub = session.declare_publisher(keys.sim)
        self.peer = ZenohPeer(session, keys, receive=receive, spin=spin)
        self.recorder = Recorder(record) if record else None
        self.battery = Battery(battery, plant.t) if battery is not None else None
        self._battery_next = plant.t
        self._battery_pub = session.declare_publisher(keys.battery)
        self._params = session.declare_queryable(keys.sim_params, self._on_params)
        failures = getattr(plant, "failures", None)
        self.failures = failures if failures is not None else Failures(plant)
        self._ready_failures: list[str] = []  # words of failures that took effect, said by the lockstep thread
        observe = self._observe
        self.lockstep = Lockstep(plant, self.peer, config, on_event=self.event, recorder=observe)
        self._clock_lock = threading.Lock()
        self._pending: list[tuple[int, object]] = []  # (the step a RUN or PAUSE stands at, its query)
        self._paused_at: int | None = None  # the step the clock stands at, while it does
        self._stand_state: tuple | None = None  # (seq, t, x, on_ground) there
        self._stand_payload: bytes | None = None  # and its StateMsg
        self.lockstep.on_pause = self._on_pause
        if paused:
            self.lockstep.pause()
        self._clock = session.declare_queryable(keys.clock, self._on_clock)
        self._token = session.liveliness().declare_token(keys.alive("sim"))
        self._done = threading.Event()
        self._status = threading.Thread(target=self._status_loop, name="sim-status", daemon=True)
        self._wall0 = time.perf_counter()
        self.finished = False
        self._status.start()

    def event(self, severity: Severity, text: str) -> None:
        if not self.quiet or severity <= Severity.WARNING:
            print(f"sim[{self.keys.vehicle}]: {text}", file=sys.stderr, flush=True)
        try:
            self._event_pub.put(wire.EventMsg(severity, "sim", text).encode())
        except Exception:
            log.exception("event not published")

    def _observe(self, seq, t, x, on_ground, thrust, torque) -> None:
        """Once per control period: the recording, the battery every UPDATE_S of simulated time, and the
        failures requested since the last period, which take effect now (before this period is integrated)."""
        if self.recorder is not None:
            self.recorder(seq, t, x, on_ground, thrust, torque)
        if self.failures.pending:
            for unit, kind, instance in self.failures.take_effect():
                _, text = self.failures.describe(unit, kind, instance)
                self.event(Severity.WARNING, f"{text} (at t = {t:.3f} s, step {seq})")
        if self.battery is None:
            return
        if t >= self._battery_next:
            self._battery_next = t + UPDATE_S - 1e-9
            b = self.battery
            b.step(t, float(x[THRUST]))
            try:
                self._battery_pub.put(wire.BatteryMsg(t, b.voltage_v, b.current_a, b.remaining, b.used_mah,
                                                      b.settings.n_cells).encode())
            except Exception:
                log.exception("battery not published")

    def _tables(self) -> list[tuple[type, object, Callable]]:
        """The simulator's parameter tables: (settings class, settings now, how to replace them)."""
        out = []
        if self.battery is not None:
            out.append((BatterySettings, self.battery.settings, lambda v: setattr(self.battery, "settings", v)))
        out.append((FailureSettings, self.failures.settings, lambda v: setattr(self.failures, "settings", v)))
        return out

    def _on_params(self, query) -> None:
        """``Keys.sim_params``: the simulator's own parameters (the battery's, ``SYS_FAILURE_EN``), as the
        controller serves its own, and failure injection (a ``FailureRequest``, answered with a ``Reply``)."""
        try:
            req = wire.decode(query.payload.to_bytes() if query.payload is not None else b"")
            if not isinstance(req, (wire.ParamRequest, wire.FailureRequest)):
                raise wire.WireError(f"{type(req).__name__} is not a simulator request")
        except wire.WireError as exc:
            query.reply(self.keys.sim_params, wire.ParamReply(Result.INVALID, (), str(exc)).encode())
            return
        if isinstance(req, wire.FailureRequest):
            result, text = self.failures.apply(req.unit, req.kind, req.instance)
            query.reply(self.keys.sim_params, wire.Reply(result, "" if result == Result.ACCEPTED else text).encode())
            return
        tables = self._tables()
        table = [(spec.name, float(getattr(now, spec.field))) for cls, now, _ in tables for spec in param_table(cls)]
        values = dict(table)
        if req.op == wire.ParamOp.LIST:
            reply = wire.ParamReply(Result.ACCEPTED, tuple(table))
        elif req.name not in values:
            reply = wire.ParamReply(Result.UNKNOWN, (), f"no parameter {req.name!r}")
        elif req.op == wire.ParamOp.GET:
            reply = wire.ParamReply(Result.ACCEPTED, ((req.name, values[req.name]),))
        else:
            cls, now, replace = next((c, n, r) for c, n, r in tables
                                     if req.name in {spec.name for spec in param_table(c)})
            try:
                replace(with_param(now, req.name, req.value))
                reply = wire.ParamReply(Result.ACCEPTED, ((req.name, float(req.value)),))
            except (ValueError, TypeError) as exc:
                reply = wire.ParamReply(Result.INVALID, ((req.name, values[req.name]),), str(exc))
        query.reply(self.keys.sim_params, reply.encode())

    # ------------------------------------------------------------ clock control
    def _snapshot(self) -> tuple[int, float, object, bool]:
        p = self.lockstep.plant
        return self.lockstep.seq, float(p.t), p.x, bool(p.on_ground)

    def _clock_reply(self, query, paused: bool, result: Result = Result.ACCEPTED, text: str = "",
                     where: tuple | None = None) -> None:
        seq, t, x, on_ground = where if where is not None else self._snapshot()
        try:
            query.reply(self.keys.clock, wire.ClockReply(result, seq, t, paused, x, on_ground, text).encode())
        except Exception:
            log.exception("clock reply not sent")
        finally:
            try:
                query.drop()  # the final reply: the asker stops waiting
            except Exception:
                pass

    def _on_pause(self, seq: int, t: float, payload: bytes) -> None:
        """The lockstep stands at step ``seq``: tell the ground, answer the requests waiting for it."""
        self.peer.publish_telemetry(payload)
        self._stand_payload = payload
        p = self.lockstep.plant
        with self._clock_lock:
            self._paused_at = seq
            self._stand_state = (seq, t, p.x, bool(p.on_ground))
            done = [q for target, q in self._pending if target <= seq]
            self._pending = [(target, q) for target, q in self._pending if target > seq]
        for q in done:
            self._clock_reply(q, True, where=self._stand_state)
        self._publish_status(self.lockstep.t, time.perf_counter(), SimState.PAUSED)

    def _release_pending(self, why: str) -> None:
        with self._clock_lock:
            pending, self._pending = self._pending, []
        for _, q in pending:
            self._clock_reply(q, False, Result.FAILED, why)

    def _on_clock(self, query) -> None:
        """``Keys.clock``: ClockRequest (the gate) and FlushRequest (the record)."""
        try:
            buf = query.payload.to_bytes() if query.payload is not None else b""
            try:
                req = wire.decode(buf)
                if not isinstance(req, (wire.ClockRequest, wire.FlushRequest)):
                    raise wire.WireError(f"{type(req).__name__} is not a clock request")
            except wire.WireError as exc:
                self._clock_reply(query, self.lockstep.paused, Result.INVALID, str(exc))
                return
            if isinstance(req, wire.FlushRequest):
                rows = self.recorder.flush() if self.recorder is not None else 0
                query.reply(self.keys.clock, wire.Reply(Result.ACCEPTED, str(rows)).encode())
                query.drop()
                return
            self._clock_request(query, req)
        except Exception:
            log.exception("clock request failed")

    def _clock_request(self, query, req) -> None:
        ls = self.lockstep
        if not math.isnan(req.speed):
            ls.set_speed(req.speed)
        if req.op == wire.ClockOp.STATUS:
            with self._clock_lock:
                at = self._stand_state if ls.paused and self._paused_at is not None else None
            self._clock_reply(query, at is not None, where=at)
            return
        if self._done.is_set() or self.finished:
            self._clock_reply(query, False, Result.FAILED, f"the simulation finished at t={ls.t:.3f} s")
            return
        superseded = []
        with self._clock_lock:
            superseded, self._pending = self._pending, []
            if req.op == wire.ClockOp.FREE:
                ls.free()
                self._paused_at = None
                now = None
            else:
                if req.op == wire.ClockOp.RUN:
                    target = ls.allow(req.steps)
                elif req.op == wire.ClockOp.RUN_TO:
                    target = ls.allow_to(req.steps)
                else:
                    target = ls.pause()
                if self._paused_at is not None and ls.paused and target == self._paused_at:
                    now = self._stand_state  # standing there already
                else:
                    if self._paused_at is not None and target != self._paused_at:
                        self._paused_at = None  # it moves on
                    self._pending.append((target, query))
                    now = False
        for _, q in superseded:
            self._clock_reply(q, False, Result.FAILED, "superseded by a later clock request")
        if now is None:
            self._clock_reply(query, False)
        elif now is not False:
            self._clock_reply(query, True, where=now)

    def _status_loop(self) -> None:
        last_t, last_w = self.lockstep.t, time.perf_counter()
        while not self._done.wait(0.5):
            if self.lockstep.paused and self._stand_payload is not None:
                self.peer.publish_telemetry(self._stand_payload)  # a ground link that came late hears it too
            self._publish_status(last_t, last_w)
            last_t, last_w = self.lockstep.t, time.perf_counter()

    def _publish_status(self, last_t: float, last_w: float, state: SimState | None = None) -> None:
        ls = self.lockstep
        t = ls.t
        w = time.perf_counter()
        rtf = (t - last_t) / (w - last_w) if w > last_w else 0.0
        if state is None:
            state = SimState.PAUSED if ls.paused else ls.state
        msg = wire.SimStatusMsg(ls.seq, t, state, ls.config.speed,
                                rtf if math.isfinite(rtf) else 0.0)
        try:
            self._sim_pub.put(msg.encode())
        except Exception:
            pass

    def run(self, duration: float | None = None) -> int:
        """Run for ``duration`` s of simulated time (None: until :meth:`stop`); returns steps done."""
        ls = self.lockstep
        w0 = time.perf_counter()
        t0 = ls.t
        try:
            done = ls.run(duration=duration)
        finally:
            self.finished = True
            self._release_pending(f"the simulation stopped at t={ls.t:.3f} s")
            if self.recorder is not None:
                self.recorder.close()
        if ls.first_run_wall is not None:  # from the first command on, not the wait for a controller
            w0, t0 = ls.first_run_wall, ls.first_run_t
        wall = time.perf_counter() - w0
        if duration is not None and done == int(round(duration / ls.config.control_dt)):
            self._publish_status(t0, w0, SimState.FINISHED)
            self.event(Severity.INFO, f"finished at t={ls.t:.3f} s: {done} steps, {wall:.2f} s wall since the "
                                      f"controller came ({(ls.t - t0) / wall if wall > 0 else 0:.1f}x real time)")
        return done

    def stop(self) -> None:
        self.lockstep.stop()

    def close(self) -> None:
        self._done.set()
        self._release_pending("the simulator is closing")
        self.peer.close()
        for obj in (self._token, self._event_pub, self._sim_pub, self._battery_pub, self._params, self._clock):
            try:
                obj.undeclare()
            except Exception:
                pass


# ----------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------
def build_parser(prog: str = "python -m sitl") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="The simulator: plant, actuators, disturbances and the clock, in lockstep with "
                    "a controller process over zenoh.",
    )
    p.add_argument("--vehicle", default="1", metavar="ID", help="vehicle id: key prefix vtol/ID/ (default 1)")
    p.add_argument("--scenario", default=None, metavar="NAME|FILE",
                   help="scenario TOML (shipped name such as 'paper', or a path): vehicle, initial state, "
                        "disturbance, ground, time steps, duration")
    p.add_argument("--speed", type=float, default=1.0,
                   help="pacing: 0 = as fast as lockstep allows, 1 = wall clock (default), s = s x wall clock")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds to run, then exit (default: the scenario's, or forever)")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="write every control period (state sent, command applied) here: Parquet, or CSV for "
                        "a .csv path")
    p.add_argument("--paused", action="store_true",
                   help="start with the clock standing at the first state; it runs on clock requests "
                        "(vtol/ID/clock) only")
    p.add_argument("--reply-timeout", type=float, default=0.25, metavar="S",
                   help="wall seconds without a reply before the vehicle is held (default 0.25)")
    p.add_argument("--receive", choices=("recv", "queue"), default="recv", help=argparse.SUPPRESS)
    p.add_argument("--spin-us", type=float, default=1000.0, metavar="US",
                   help="poll for the controller's reply this long before sleeping (default 1000; 0: sleep)")
    add_cpu_argument(p)
    g = p.add_argument_group("without --scenario")
    g.add_argument("--disturbance", choices=("none", "paper"), default="none",
                   help="external disturbance (default none)")
    g.add_argument("--no-ground", action="store_true", help="free flight, no ground plane (starts hovering)")
    g.add_argument("--plant-dt", type=float, default=0.001, metavar="S", help="RK4 step (default 0.001)")
    g.add_argument("--control-dt", type=float, default=0.002, metavar="S", help="control period (default 0.002)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings on stderr")
    add_environment_arguments(p)
    add_bus_arguments(p)
    return p


def main(argv: list[str] | None = None, prog: str = "python -m sitl") -> int:
    args = build_parser(prog).parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(levelname)s: %(message)s")
    try:
        keys = Keys(args.vehicle)
        env = environment_from_args(args)
        if args.scenario:
            from controller.scenario import load_scenario

            scenario = load_scenario(args.scenario)
            plant = build_plant(scenario, seed=args.seed, **env.plant_options)
            control_dt = scenario.control_dt
            duration = scenario.duration if args.duration is None else args.duration
        else:
            plant = build_plant(disturbance=args.disturbance, ground=not args.no_ground, plant_dt=args.plant_dt,
                                seed=args.seed, **env.plant_options)
            control_dt = args.control_dt
            duration = args.duration
        plant = env.world(plant)
        config = LockstepConfig(control_dt=control_dt, speed=args.speed, reply_timeout=args.reply_timeout)
        bus = bus_config_from_args(args, role="sim")
        session = open_session(bus)
        pin(args.cpu)  # after the session: zenoh's threads keep every core (controller.transport.affinity)
    except (ValueError, FileNotFoundError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # zenoh refuses an endpoint or a config
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        server = SimServer(session, keys, plant, config, record=args.record, receive=args.receive,
                           quiet=args.quiet, spin=args.spin_us * 1e-6, paused=args.paused, seed=args.seed)
    except Exception as exc:  # the record cannot be written
        session.close()
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        ep = ", ".join(bus.listen) or "(config file)"
        print(f"sim[{keys.vehicle}]: listening on {ep}; speed {args.speed:g}; "
              f"duration {'forever' if duration is None else f'{duration:g} s'}", file=sys.stderr, flush=True)

    result: dict = {}

    def work() -> None:
        try:
            result["steps"] = server.run(duration)
        except BaseException as exc:  # report, then let main exit
            result["error"] = exc
        finally:
            finished.set()

    finished = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: server.stop())
    worker = threading.Thread(target=work, name="lockstep", daemon=True)
    worker.start()
    try:
        while not finished.wait(0.5):
            pass
    except KeyboardInterrupt:
        server.stop()
        finished.wait(2.0)
    finally:
        server.close()
        session.close()
    if "error" in result:
        print(f"{prog}: error: {result['error']!r}", file=sys.stderr)
        return 1
    return 0
