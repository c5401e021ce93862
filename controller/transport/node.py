"""The controller process: state in, command out, in lockstep with the simulator.

Two layers:

:class:`ControlLoop`
    Transport-free. ``on_state(payload) -> command payload`` for one
    ``StateMsg`` or ``SensedStateMsg`` (the state with the period's sensor
    samples, handed to the estimator as ``update(t, x, meas)``): decodes and
    checks it (a malformed or non-finite state is
    rejected and logged, never reaches the control law), answers a repeated
    state from its cache without stepping the controller again (the
    simulator re-sends state ``k`` while it waits), re-initialises the pilot
    and the estimator from the state on the first message and whenever the
    sequence jumps (a restarted controller or simulator), hands the state to
    the estimator (:mod:`controller.estimation`, with ``landed``: the
    pilot's ``landed`` when it has one, else the state's ``on_ground``) and
    its estimate to ``pilot.step(seq, t, x, on_ground)`` once per new step;
    a pilot with ``bind_estimator`` is given the estimator's ``health``
    (:class:`~controller.estimation.health.EstimatorHealth`) to read;
    :meth:`ControlLoop.prepare`, called once the reply is out, hands the
    announced ``StateMsg.t_next`` to ``pilot.prepare`` to sample the next
    reference while the simulator integrates.

:class:`ControllerNode`
    The zenoh side: subscribes to ``Keys.state``, publishes ``Keys.command``
    (express), serves ``CommandRequest``/``MissionRequest``/``ParamRequest``
    on ``Keys.request`` as a queryable, publishes ``StatusMsg`` every
    ``status_every`` steps (at most ``status_max_hz`` of wall time) and the
    pilot's ``EventMsg`` lines, holds the liveliness token
    ``Keys.alive("controller")`` and watches the simulator's. It answers a
    ``StatusRequest`` with the pilot's ``StatusMsg`` of the last step (exact
    while the simulator's clock stands) and, with ``record``, keeps the
    full-rate record (:mod:`controller.transport.record`, one row per new step, written
    on a ``FlushRequest`` and on close); with ``flight_log``, the ULog flight logs
    (:mod:`controller.flightlog`: each new step, after the reply and the
    reference's sampling; the events, parameter changes and battery samples),
    which it lists and serves on ``LogListRequest``/``LogDataRequest``/``LogEraseRequest``. When the pilot's ``armed`` or
    ``mission_reached`` changes in a step, its ``StatusMsg`` goes on the
    command key just before that step's command (the simulator's clock
    judges a flight by it, :mod:`sitl.runtime.flight_check`; a repeated state
    gets it again before the repeated command).

The *pilot* is what :class:`Pilot` says: the
:class:`~controller.autopilot.manager.Autopilot` (modes, missions,
parameters) or :class:`~controller.autopilot.pilot.TrackPilot`.

Over 500 lines: the controller process's loop (:class:`ControlLoop`, the lockstep's hot path) and
its zenoh node share the wire fast path and the pilot protocol kept here.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import struct
import sys
import threading
import time
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from controller.transport import wire
from controller.model.enums import Result
from controller.model.measurements import empty_measurements
from controller.transport.bus import LivelinessWatch
from controller.transport.keys import Keys
from controller.estimation.base import Estimator
from controller.estimation.truth import TruthEstimator
from controller.estimation.wind import WindEstimator
from controller.model.enums import Severity

__all__ = ["Pilot", "ControlLoop", "ControllerNode"]

log = logging.getLogger("controller.transport.node")

_STATE = wire.STATE_BODY
_STATE_HEAD = wire.StateMsg._HEAD
_STATE_LEN = len(_STATE_HEAD) + _STATE.size
_X_OFFSET = len(_STATE_HEAD) + 16  # x follows the header, seq (u64) and t (f64)
_CMD = wire.COMMAND_BODY
_CMD_HEAD = wire.CommandMsg._HEAD
_REPLY = struct.Struct(f"<{len(_CMD_HEAD)}s{_CMD.format.lstrip('<')}")  # header and body in one pack
assert len(wire.encode_state(0, 0.0, np.zeros(16), False)) == _STATE_LEN
_SENSED_HEAD = wire.SensedStateMsg._HEAD
_SEQ_T = struct.Struct("<Qd")
_SENSED_X_END = _X_OFFSET + 16 * 8  # a SensedStateMsg starts as a StateMsg: seq, t and x at the same offsets


@runtime_checkable
class Pilot(Protocol):
    """The controller process's view of its pilot (all calls on simulated time)."""

    #: True when every method serialises itself (the node then adds no lock around ``step``/``prepare``).
    thread_safe: bool
    #: Events not drained yet; read without a lock, only to see whether there are any.
    events: list

    def reset(self, t: float, x: np.ndarray) -> None:
        """Re-initialise the control law's observers from state ``x`` at ``t``."""

    def step(self, seq: int, t: float, x: np.ndarray, on_ground: bool) -> tuple[float, np.ndarray]:
        """The command ``(thrust N, torque_body N m)`` for the state ``x`` (a read-only view: copy to keep)."""

    def prepare(self, t: float) -> None:
        """Between steps: get ready for the step at ``t`` (sample the reference there)."""

    def handle_command(self, req: wire.CommandRequest) -> wire.Reply: ...

    def handle_mission(self, req: wire.MissionRequest) -> wire.Reply: ...

    def handle_param(self, req: wire.ParamRequest) -> wire.ParamReply: ...

    def handle_rally(self, req: wire.RallyRequest) -> wire.Reply: ...

    def handle_fence(self, req: wire.FenceRequest) -> wire.Reply: ...

    def record_row(self, seq: int, t: float) -> tuple:
        """The full-rate record's row of the last step (:data:`~controller.transport.record.CONTROL_COLUMNS`)."""

    def handle_battery(self, msg: wire.BatteryMsg) -> None: ...

    def handle_setpoint(self, msg) -> None:
        """A sample of a stream from the ground (one of ``wire.SETPOINT_RECORDS``), as it comes."""

    def status(self, seq: int, t: float) -> wire.StatusMsg: ...

    def drain_events(self) -> list[wire.EventMsg]:
        """The events since the last call, oldest first."""

    #: Moves whenever :meth:`log_status` may have changed (read every step by the flight log).
    log_version: int

    def log_status(self) -> tuple:
        """(mode, armed, in a failsafe, StatusFlag bits) for the flight log."""

    def log_setpoint(self) -> tuple:
        """The last step's setpoints for the flight log (:meth:`controller.autopilot.manager.Autopilot.log_setpoint`)."""


class ControlLoop:
    """One state payload in, one command payload out (module docstring).

    Parameters
    ----------
    pilot : Pilot
        ``step(seq, t, x, on_ground) -> (thrust_N, torque_body_Nm)``; see the module docstring.
    lock : threading.Lock, optional
        Held around every call into the pilot (requests come from other threads),
        except ``step`` and ``prepare`` of a pilot whose ``thread_safe`` is True (it locks itself).
        ``step`` is given ``x`` as a read-only view of the payload: a pilot copies
        what it keeps.
    estimator : Estimator, optional
        Turns each state into what the pilot flies on; default
        :class:`~controller.estimation.truth.TruthEstimator`.
    """

    def __init__(self, pilot: Pilot, lock: threading.Lock | None = None,
                 estimator: Estimator | None = None) -> None:
        self.pilot = pilot
        self.estimator = estimator if estimator is not None else TruthEstimator()
        self.lock = lock if lock is not None else threading.Lock()
        self.last_seq: int | None = None
        self.last_t = math.nan
        self.last_reply: bytes | None = None
        self.next_t = math.nan  # the simulator's announced time of the next state
        # a pilot that serialises its own calls (Autopilot) needs no second lock around step and prepare
        self._step_lock = contextlib.nullcontext() if pilot.thread_safe else self.lock
        self.steps = 0
        self.resets = 0
        self.rejected = 0
        self.duplicates = 0
        self.meas = empty_measurements()  # the sensor block of the last SensedStateMsg
        self.x = None  # the last new step's true state (a read-only view of its payload)
        self.estimate = None  # what the estimator made of it
        self.step_meas = None  # its sensor block (None: a StateMsg)
        self._needs_meas = bool(getattr(self.estimator, "needs_measurements", False))
        self.on_ground = False  # the last state's
        bind, health = getattr(pilot, "bind_estimator", None), getattr(self.estimator, "health", None)
        if bind is not None and health is not None:  # the pilot reads the estimator's health when it needs it
            bind(health)

    def on_state(self, payload) -> bytes | None:
        """The command payload answering state ``payload``, or None when rejected."""
        if len(payload) != _STATE_LEN or payload[:4] != _STATE_HEAD:
            if payload[:4] == _SENSED_HEAD:
                return self._on_sensed(payload)
            return self._reject(payload)
        vals = _STATE.unpack_from(payload, 4)
        seq = vals[0]
        t = vals[1]
        if seq == self.last_seq and t == self.last_t:
            self.duplicates += 1
            return self.last_reply
        try:
            if not math.isfinite(math.fsum(vals[1:18])):  # also rejects finite values whose sum overflows
                return self._reject(payload)
        except (OverflowError, ValueError):
            return self._reject(payload)
        if self._needs_meas:
            return self._reject(payload, f"estimator {self.estimator.name} needs sensor samples: "
                                         "the simulator sends none (start it with --sensors)")
        return self._step(vals, np.frombuffer(payload, np.float64, 16, _X_OFFSET), None)

    def _on_sensed(self, payload) -> bytes | None:
        """A ``SensedStateMsg``: checked (:func:`controller.transport.wire.decode_sensed_into`), then as a state."""
        if len(payload) >= _SENSED_X_END:  # a repeat: answered from the cache without decoding its sensors
            seq, t = _SEQ_T.unpack_from(payload, 4)
            if seq == self.last_seq and t == self.last_t:
                self.duplicates += 1
                return self.last_reply
        try:
            vals = wire.decode_sensed_into(payload, self.meas)
        except wire.WireError as exc:
            return self._reject(payload, str(exc))
        return self._step(vals, np.frombuffer(payload, np.float64, 16, _X_OFFSET), self.meas)

    def _step(self, vals: tuple, x: np.ndarray, meas: np.ndarray | None) -> bytes | None:
        """A checked new state (``vals`` the StateMsg body, ``x`` a read-only view): estimator, pilot, reply."""
        seq = vals[0]
        t = vals[1]
        pilot = self.pilot
        if self.last_seq is None or seq != self.last_seq + 1:
            with self.lock:
                self.estimator.reset(t, x.copy())
                pilot.reset(t, x.copy())
            self.resets += 1
            if self.last_seq is not None:
                log.warning("state seq %d after %d: controller re-initialised from t=%.3f s", seq, self.last_seq, t)
        self.x, self.step_meas = x, meas
        self.on_ground = vals[18] != 0
        landed = getattr(pilot, "landed", None)  # the pilot's land detector, else the simulator's contact
        landed = self.on_ground if landed is None else bool(landed)
        x = self.estimator.update(t, x, landed=landed) if meas is None else \
            self.estimator.update(t, x, meas, landed=landed)
        self.estimate = x
        with self._step_lock:
            thrust, torque = pilot.step(seq, t, x, self.on_ground)
        self.next_t = vals[19]
        thrust = float(thrust)
        tx, ty, tz = torque.tolist() if isinstance(torque, np.ndarray) else map(float, torque)
        if not math.isfinite(thrust + tx + ty + tz):
            log.error("controller produced a non-finite command at t=%.3f s: not sent", t)
            self.last_seq = None  # re-initialise on the next state
            return None
        reply = _REPLY.pack(_CMD_HEAD, seq, t, thrust, tx, ty, tz)
        self.last_seq = seq
        self.last_t = t
        self.last_reply = reply
        self.steps += 1
        return reply

    def prepare(self) -> None:
        """After the reply is out: let the pilot sample its reference for the announced next state.

        Moves ``trajectory.sample`` off the lockstep's critical path (~9 us a
        step measured); the command is the same either way.
        """
        t = self.next_t
        if t > self.last_t:  # False for nan
            with self._step_lock:
                self.pilot.prepare(t)

    def _reject(self, payload, why: str | None = None) -> None:
        self.rejected += 1
        if self.rejected <= 5 or self.rejected % 1000 == 0:
            if why is None:
                try:
                    wire.StateMsg.decode(payload)
                    why = "unexpected layout"
                except wire.WireError as exc:
                    why = str(exc)
            log.error("state #%d rejected: %s", self.rejected, why)
        return None


class ControllerNode:
    """Serves one vehicle's controller over zenoh (module docstring).

    Parameters
    ----------
    session : zenoh.Session
    keys : Keys
    pilot
        The autopilot; reset from the first state it is given.
    status_every : int
        Publish a ``StatusMsg`` every this many steps...
    status_max_hz : float
        ...but at most this often (wall clock; 0: no limit).
    on_sim_change : callable(bool), optional
        Called when the simulator's liveliness token appears / disappears.
    record : path, optional
        Keep the full-rate record here (Parquet, or CSV for a ``.csv`` path).
    estimator : Estimator, optional
        What the pilot flies on (:class:`ControlLoop`); default the truth. One
        that reports (``summary()``, the EKF) is published with each status
        as an ``EstimatorStatusMsg`` on ``Keys.estimate``, with the wind read
        back from the ESO (:mod:`controller.estimation.wind`).
    """

    def __init__(self, session, keys: Keys, pilot, *, status_every: int = 10, status_max_hz: float = 50.0,
                 on_sim_change: Callable[[bool], None] | None = None, receive: str = "recv",
                 spin: float = 0.001, record=None, estimator: Estimator | None = None,
                 flight_log=None) -> None:
        import zenoh

        self.recorder = None
        if record is not None:
            from controller.transport.record import CONTROL_COLUMNS, CONTROL_INTS, RecordWriter

            self.recorder = RecordWriter(record, CONTROL_COLUMNS, lambda item: item, ints=CONTROL_INTS)

        self._zenoh = zenoh
        self.session = session
        self.keys = keys
        self.pilot = pilot
        self.status_every = max(1, int(status_every))
        # status is for telemetry: faster than the ground can use only costs lockstep time
        # (Autopilot.status takes ~0.1 ms), so at most status_max_hz of wall time
        self.status_period = 1.0 / status_max_hz if status_max_hz > 0 else 0.0
        self.loop = ControlLoop(pilot, estimator=estimator)
        # an estimator that reports (the EKF): its estimate and the wind go to the ground on Keys.estimate
        self._estimate_pub = session.declare_publisher(keys.estimate) if hasattr(self.loop.estimator, "summary") \
            else None
        self._wind = WindEstimator()
        self.flight_log = None
        if flight_log is not None:
            from controller.flightlog.logger import FlightLogger

            law = getattr(pilot, "controller", None)
            nominal = getattr(pilot, "nominal", None) or getattr(law, "nominal")
            self.flight_log = FlightLogger(flight_log, pilot, self.loop.estimator, flight_log.home_position(), nominal,
                                           getattr(law, "variant", ""))
        self._stop = False
        self._on_sim_change = on_sim_change
        self._cmd_pub = session.declare_publisher(keys.command, express=True)
        self._status_pub = session.declare_publisher(keys.status)
        self._event_pub = session.declare_publisher(keys.event)
        if receive not in ("recv", "callback", "direct"):
            raise ValueError("receive must be 'recv', 'callback' or 'direct'")
        self.receive = receive
        # s: when states come faster than this (an unpaced lockstep), poll for the next one this
        # long, yielding the CPU, before blocking: keeps the core and its caches (measured ~20% faster)
        self.spin = float(spin)
        self._n = 0
        self._next_status = 0.0
        self._active = False
        if receive == "recv":
            self._state_sub = session.declare_subscriber(keys.state, zenoh.handlers.FifoChannel(64))
        else:  # measured alternatives: a zenoh Python callback thread, or the network thread itself
            self._state_sub = session.declare_subscriber(
                keys.state, zenoh.handlers.Callback(self._on_sample, indirect=(receive == "callback")))
        self._queryable = session.declare_queryable(keys.request, self._on_query)
        self._setpoint_sub = session.declare_subscriber(keys.setpoint, self._on_setpoint)
        self._battery_sub = session.declare_subscriber(keys.battery, self._on_battery)
        # the simulator's and the link's events, for the flight log (the controller's own are logged as said)
        self._event_sub = session.declare_subscriber(keys.event, self._on_event) if self.flight_log else None
        self.bad_setpoints = 0
        # the status the simulator's clock judges a flight by, sent when it changes (module docstring)
        self._judged = hasattr(pilot, "armed") and hasattr(pilot, "mission_reached")
        self._judged_key: tuple | None = None
        self._judged_status: bytes | None = None
        self.sim = LivelinessWatch(session, keys.alive("sim"), self._sim_changed)
        self._token = None
        self._thread: threading.Thread | None = None
        self.bad_requests = 0

    # ------------------------------------------------------------------
    def start(self) -> None:
        """Declare the liveliness token and start answering states (in a thread)."""
        self._active = True
        if self.receive == "recv":
            self._thread = threading.Thread(target=self._run, name="control-loop", daemon=True)
            self._thread.start()
        self._token = self.session.liveliness().declare_token(self.keys.alive("controller"))

    def stop(self) -> None:
        self._stop = True
        self._active = False
        try:
            self.session.put(self.keys.state, b"",
                             allowed_destination=self._zenoh.Locality.SESSION_LOCAL)
        except Exception:
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def close(self) -> None:
        self.stop()
        for obj in (self._token, self._queryable, self._state_sub, self._setpoint_sub, self._battery_sub,
                    self._event_sub):
            try:
                if obj is not None:
                    obj.undeclare()
            except Exception:
                pass
        self.sim.close()
        if self.recorder is not None:
            try:
                self.recorder.close()
            except Exception:
                log.exception("the record was not written")
        if self.flight_log is not None:
            try:
                self.flight_log.close()
            except Exception:
                log.exception("the flight log was not closed")

    def event(self, severity: Severity, text: str) -> None:
        """Say ``text`` on stderr and as an ``EventMsg``."""
        print(f"controller[{self.keys.vehicle}]: {text}", file=sys.stderr, flush=True)
        if self.flight_log is not None:
            self.flight_log.event(int(severity), text)
        try:
            self._event_pub.put(wire.EventMsg(severity, "controller", text).encode())
        except Exception:
            log.exception("event not published")

    # ------------------------------------------------------------------
    def _sim_changed(self, present: bool) -> None:
        if present:
            self.event(Severity.INFO, "simulator connected")
        else:
            self.event(Severity.WARNING, "simulator lost (liveliness token gone)")
        if self._on_sim_change is not None:
            self._on_sim_change(present)

    def _run(self) -> None:
        recv = self._state_sub.recv
        try_recv = self._state_sub.try_recv
        handle = self._handle
        spin = self.spin
        clock = time.perf_counter
        yield_ = os.sched_yield
        last = 0.0
        fast = False  # states came less than `spin` apart: poll for the next one instead of sleeping
        while not self._stop:
            sample = None
            if fast:
                end = clock() + spin
                while sample is None and clock() < end:
                    sample = try_recv()
                    if sample is None:
                        yield_()
            try:
                if sample is None:
                    sample = recv()
            except Exception:  # the subscriber was closed
                break
            now = clock()
            fast = spin > 0 and now - last < spin
            last = now
            payload = sample.payload.to_bytes()
            if payload:  # empty: a wake-up
                handle(payload)

    def _on_sample(self, sample) -> None:
        if self._active:
            payload = sample.payload.to_bytes()
            if payload:
                self._handle(payload)

    def _handle(self, payload: bytes) -> None:
        """One state: reply first (the simulator waits), then telemetry."""
        loop = self.loop
        steps, resets = loop.steps, loop.resets
        reply = loop.on_state(payload)
        if reply is None:
            return
        put = self._cmd_pub.put
        if self._judged:
            if loop.steps != steps:
                pilot = self.pilot
                key = (pilot.armed, pilot.mission_reached)
                if key != self._judged_key or loop.resets != resets:
                    self._judged_key = key
                    self._judged_status = self._status_payload()
                    if self._judged_status is not None:
                        put(self._judged_status)
            elif self._judged_status is not None:  # a repeat: the first answer may have been lost
                put(self._judged_status)
        put(reply)
        if loop.steps != steps:  # a new step, not a repeat
            rec = self.recorder
            if rec is not None:
                seq, t = loop.last_seq, loop.last_t
                rec.append((seq, t, *self.pilot.record_row(seq, t)))
            loop.prepare()
            flog = self.flight_log
            if flog is not None:
                flog.step(loop.last_t, loop.x, loop.estimate, loop.step_meas, loop.on_ground)
            self._n += 1
            if self._n >= self.status_every:
                now = time.perf_counter()
                if now >= self._next_status:
                    self._n = 0
                    self._next_status = now + self.status_period
                    self._publish_status()
            if self.pilot.events:
                self._publish_events()

    def _status_payload(self) -> bytes | None:
        """The pilot's ``StatusMsg`` of the last step, encoded (None if it cannot say)."""
        try:
            with self.loop.lock:
                return self.pilot.status(self.loop.last_seq, self.loop.last_t).encode()
        except Exception:
            log.exception("status not made")
            return None

    def _publish_status(self) -> None:
        try:
            with self.loop.lock:
                msg = self.pilot.status(self.loop.last_seq, self.loop.last_t)
            self._status_pub.put(msg.encode())
        except Exception:
            log.exception("status not published")
            return
        if self._estimate_pub is not None:
            self._publish_estimate(msg)

    def _publish_estimate(self, status: wire.StatusMsg) -> None:
        """The estimator's view (``EstimatorStatusMsg``), with the wind read back from the ESO's estimate."""
        try:
            with self.loop.lock:
                s = self.loop.estimator.summary()
            if self.loop.on_ground:  # the ESO sees the ground's reaction, not the wind: hold the last estimate
                wind, var_h, acc_h = self._wind.wind, self._wind.var_horiz, float(math.hypot(*s["vel_sd"][0:2]))
            else:
                wind, var_h, acc_h = self._wind.update(s["t"], s["x"][3:6], status.dist_accel_ned, s["vel_sd"])
            self._estimate_pub.put(wire.EstimatorStatusMsg(**s, wind_ned=wind, wind_var_horiz=var_h,
                                                           wind_horiz_accuracy=acc_h).encode())
        except Exception:
            log.exception("estimate not published")

    def _publish_events(self) -> None:
        with self.loop.lock:
            pending = self.pilot.drain_events()
        flog = self.flight_log
        for ev in pending:
            if flog is not None:
                flog.event(int(ev.severity), ev.text)
            try:
                self._event_pub.put(ev.encode())
            except Exception:
                log.exception("event not published")

    def _on_setpoint(self, sample) -> None:
        """``Keys.setpoint``: decode (a malformed sample is counted and dropped) and hand to the pilot."""
        try:
            msg = wire.decode(sample.payload.to_bytes())
            if not isinstance(msg, wire.SETPOINT_RECORDS):
                raise wire.WireError(f"{type(msg).__name__} is not a setpoint")
        except wire.WireError as exc:
            self.bad_setpoints += 1
            if self.bad_setpoints <= 5 or self.bad_setpoints % 1000 == 0:
                log.error("setpoint #%d rejected: %s", self.bad_setpoints, exc)
            return
        try:
            self.pilot.handle_setpoint(msg)
        except Exception:
            log.exception("setpoint failed")

    def _on_battery(self, sample) -> None:
        try:
            msg = wire.BatteryMsg.decode(sample.payload.to_bytes())
        except wire.WireError as exc:
            self.bad_setpoints += 1
            log.error("battery message rejected: %s", exc)
            return
        self.pilot.handle_battery(msg)
        if self.flight_log is not None:
            self.flight_log.battery(msg.t, msg.voltage_v, msg.current_a, msg.remaining, msg.used_mah, msg.cells)

    def _on_event(self, sample) -> None:
        """``Keys.event``: the simulator's and the link's lines go to the flight log (as the adapter says them)."""
        try:
            ev = wire.EventMsg.decode(sample.payload.to_bytes())
        except wire.WireError:
            return
        if ev.source != "controller":
            text = ev.text if ev.source == "link" else f"{ev.source}: {ev.text}"
            self.flight_log.event(int(ev.severity), text)

    def _log_request(self, msg):
        """The flight logs' list, bytes or erasure (:mod:`controller.flightlog.logger`)."""
        from controller.flightlog.logger import LogError

        flog = self.flight_log
        if isinstance(msg, wire.LogListRequest):
            entries = flog.entries()[-wire.MAX_LOG_ENTRIES:] if flog is not None else []  # the newest, as PX4 lists
            return wire.LogListReply(Result.ACCEPTED, tuple((e.name, e.utc_s, e.size) for e in entries))
        if isinstance(msg, wire.LogEraseRequest):
            return wire.Reply(Result.ACCEPTED, str(flog.erase() if flog is not None else 0))
        if flog is None:
            return wire.LogDataReply(Result.UNKNOWN, msg.offset, b"", "no flight logs")
        try:
            return wire.LogDataReply(Result.ACCEPTED, msg.offset, flog.read(msg.name, msg.offset, msg.count))
        except LogError as exc:
            return wire.LogDataReply(Result.UNKNOWN, msg.offset, b"", str(exc))
        except OSError as exc:
            return wire.LogDataReply(Result.FAILED, msg.offset, b"", f"log {msg.name}: {exc.strerror or exc}")

    def _on_query(self, query) -> None:
        """``Keys.request``: decode, hand to the pilot under the lock, reply."""
        try:
            payload = query.payload
            buf = payload.to_bytes() if payload is not None else b""
            try:
                msg = wire.decode(buf)
            except wire.WireError as exc:
                self.bad_requests += 1
                log.error("request rejected: %s", exc)
                query.reply(self.keys.request, wire.Reply(Result.INVALID, str(exc)).encode())
                return
            if isinstance(msg, wire.StatusRequest):
                if self.loop.last_seq is None:
                    reply = wire.Reply(Result.DENIED, "no state yet")
                else:
                    with self.loop.lock:
                        reply = self.pilot.status(self.loop.last_seq, self.loop.last_t)
                query.reply(self.keys.request, reply.encode())
                return
            if isinstance(msg, wire.FlushRequest):
                rows = self.recorder.flush() if self.recorder is not None else 0
                if self.flight_log is not None:
                    self.flight_log.flush()
                query.reply(self.keys.request, wire.Reply(Result.ACCEPTED, str(rows)).encode())
                return
            if isinstance(msg, (wire.LogListRequest, wire.LogDataRequest, wire.LogEraseRequest)):
                query.reply(self.keys.request, self._log_request(msg).encode())
                return
            with self.loop.lock:
                if isinstance(msg, wire.CommandRequest):
                    reply = self.pilot.handle_command(msg)
                elif isinstance(msg, wire.MissionRequest):
                    reply = self.pilot.handle_mission(msg)
                elif isinstance(msg, wire.ParamRequest):
                    reply = self.pilot.handle_param(msg)
                    if (self.flight_log is not None and msg.op == wire.ParamOp.SET
                            and reply.result == Result.ACCEPTED):
                        for name, value in reply.params:
                            self.flight_log.param_changed(name, value)
                elif isinstance(msg, wire.RallyRequest):
                    reply = self.pilot.handle_rally(msg)
                elif isinstance(msg, wire.FenceRequest):
                    reply = self.pilot.handle_fence(msg)
                else:
                    reply = wire.Reply(Result.UNSUPPORTED, f"{type(msg).__name__} is not a request")
            query.reply(self.keys.request, reply.encode())
            self._publish_events()
        except Exception:
            log.exception("request failed")
            try:
                query.reply(self.keys.request, wire.Reply(Result.FAILED, "internal error").encode())
            except Exception:
                pass
