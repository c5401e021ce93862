"""The simulator's zenoh node: the lockstep's transport, clock control, status, events, battery, parameters.

The scheduler is :class:`sitl.runtime.lockstep.Lockstep`; this module gives it
a zenoh transport (:class:`ZenohPeer`), announces the simulator (liveliness
token ``Keys.alive("sim")``), publishes ``SimStatusMsg`` about twice a second
of wall time and every hold/resume notice as an ``EventMsg`` (and on stderr),
the battery (``BatteryMsg``) every 0.1 s of simulated time, serves the
battery's parameters (``Keys.sim_params``) and records every control period
when asked (:class:`sitl.runtime.recorder.Recorder`).

Parameters and failures (``Keys.sim_params``, a queryable): the simulator's
own parameter tables (the battery's, ``SYS_FAILURE_EN``) answer
``ParamRequest`` as the controller's answer theirs, and a
:class:`~controller.transport.wire.FailureRequest` (MAV_CMD_INJECT_FAILURE) is
checked and answered at once, then takes effect before the next control
period is integrated (:mod:`sitl.sensors.failures`), said in an ``EventMsg``
with the simulated time and step.

Clock control (``Keys.clock``, a queryable): a
:class:`~controller.transport.wire.ClockRequest` runs the lockstep gate
(:mod:`sitl.runtime.lockstep`): RUN ``n`` steps (or RUN_TO step ``n``) and
stand still (answered when the clock stands, with the true state there),
PAUSE, FREE, STATUS; a
:class:`~controller.transport.wire.FlightCheckRequest` runs it to a step, the
clock itself looking every so many steps whether the flight is over
(:mod:`sitl.runtime.flight_check`, with the controller's status that comes
on the command key) and standing still only there (answered with a
:class:`~controller.transport.wire.FlightCheckReply`); a
:class:`~controller.transport.wire.FlushRequest` writes the record so far.
Started paused, the clock stands at the first state (answered by the
controller, so it has the vehicle's state), which is how a run that uploads
and arms over MAVLink first starts at a fixed simulated time. While the clock
stands the decimated telemetry carries the state it stands at and
``SimStatusMsg`` says PAUSED.

The lockstep's zenoh transport is :class:`sitl.runtime.zenoh_peer.ZenohPeer`.
"""


from __future__ import annotations

import logging
import math
import sys
import threading
import time
from pathlib import Path

from controller.model.enums import Result, Severity, SimState
from controller.model.state import THRUST
from controller.params import DataclassParams, ParamServer
from controller.transport import wire
from controller.transport.keys import Keys
from sitl.physics.battery import UPDATE_S, Battery, BatterySettings
from sitl.sensors.failures import Failures
from sitl.runtime.flight_check import FlightCheck
from sitl.runtime.lockstep import Lockstep, LockstepConfig
from sitl.runtime.recorder import Recorder
from sitl.runtime.zenoh_peer import ZenohPeer

__all__ = ["SimServer"]

log = logging.getLogger("sitl.runtime.node")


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
        observe = self._observe
        self.lockstep = Lockstep(plant, self.peer, config, on_event=self.event, recorder=observe)
        self._clock_lock = threading.Lock()
        self._pending: list[tuple[int, object]] = []  # (the step a RUN or PAUSE stands at, its query)
        self._paused_at: int | None = None  # the step the clock stands at, while it does
        self._stand_state: tuple | None = None  # (seq, t, x, on_ground) there
        self._stand_payload: bytes | None = None  # and its StateMsg
        self.lockstep.on_pause = self._on_pause
        self.lockstep.on_status = self._on_status
        self.lockstep.on_limit = self._on_limit
        self._status_judged: tuple[int, bool] = (-1, True)  # the controller's (mission_reached, armed), as it came
        self._check: tuple[FlightCheck, object] | None = None  # the clock's own looks and the query they answer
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

    def _on_params(self, query) -> None:
        """``Keys.sim_params``: the simulator's own parameters (the battery's and ``SYS_FAILURE_EN``),
        served by the same :class:`~controller.params.ParamServer` as the controller's, and failure
        injection (a ``FailureRequest``, answered with a ``Reply``)."""
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            req = wire.decode(payload)
        except wire.WireError:
            req = None  # the parameter server says why
        if isinstance(req, wire.FailureRequest):
            result, text = self.failures.apply(req.unit, req.kind, req.instance)
            reply = wire.Reply(result, "" if result == Result.ACCEPTED else text).encode()
        else:
            sources = [DataclassParams(self.battery, "settings")] if self.battery is not None else []
            reply = ParamServer(*sources, DataclassParams(self.failures, "settings")).answer(payload)
        query.reply(self.keys.sim_params, reply)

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
            running, self._check = self._check, None
        for q in done:
            self._clock_reply(q, True, where=self._stand_state)
        if running is not None:
            self._check_reply(running, self._stand_state)
        self._publish_status(self.lockstep.t, time.perf_counter(), SimState.PAUSED)

    def _release_pending(self, why: str) -> None:
        with self._clock_lock:
            pending, self._pending = self._pending, []
            running, self._check = self._check, None
        for _, q in pending:
            self._clock_reply(q, False, Result.FAILED, why)
        if running is not None:
            self._check_reply(running, None, Result.FAILED, why)

    # ------------------------------------------------------------ the clock's own looks
    def _on_status(self, payload: bytes) -> None:
        """The controller's StatusMsg on the command key (lockstep thread): what a look judges by."""
        try:
            st = wire.StatusMsg.decode(payload)
        except wire.WireError as exc:
            log.error("status on the command key rejected: %s", exc)
            return
        self._status_judged = (int(st.mission_reached), bool(st.armed))

    def _on_limit(self, seq: int) -> bool:
        """At the limit (lockstep thread, the gate held): a look of the flight check; True when it went on."""
        running = self._check
        if running is None:
            return False
        p = self.lockstep.plant
        reached, armed = self._status_judged
        nxt = running[0].look(seq, float(-p.x[2]), bool(p.on_ground), reached, armed)
        if nxt is None:
            return False
        self.lockstep.allow_to(nxt)
        return True

    def _check_reply(self, running, where, result: Result = Result.ACCEPTED, text: str = "") -> None:
        """Answer the query of ``running`` (a FlightCheck and its query): where the clock stands, or failed."""
        check, query = running
        seq, t, x, on_ground = where if where is not None else self._snapshot()
        try:
            query.reply(self.keys.clock, wire.FlightCheckReply(
                result, seq, t, where is not None, x, on_ground, check.over, check.airborne, check.looks,
                text).encode())
        except Exception:
            log.exception("flight check reply not sent")
        finally:
            try:
                query.drop()
            except Exception:
                pass

    def _flight_check(self, query, req) -> None:
        """A :class:`~controller.transport.wire.FlightCheckRequest`: run on, the clock looking by itself."""
        ls = self.lockstep
        start = ls.seq
        if req.every < 1:
            self._check_reply((FlightCheck(start, start, 1, 0, False), query), None, Result.INVALID,
                              "a flight check looks every 1 step or more")
            return
        if not math.isnan(req.speed):
            ls.set_speed(req.speed)
        check = FlightCheck(start, max(int(req.steps), start), int(req.every), int(req.items), req.airborne)
        if self._done.is_set() or self.finished:
            self._check_reply((check, query), None, Result.FAILED, f"the simulation finished at t={ls.t:.3f} s")
            return
        now = None
        with self._clock_lock:
            superseded, self._pending = self._pending, []
            old, self._check = self._check, None
            if check.final <= start and ls.paused and self._paused_at is not None:
                now = self._stand_state  # nowhere to go: answered where it stands
            else:
                self._check = (check, query)
                self._paused_at = None  # it moves on
                ls.allow_to(check.first())
        for _, q in superseded:
            self._clock_reply(q, False, Result.FAILED, "superseded by a later clock request")
        if old is not None:
            self._check_reply(old, None, Result.FAILED, "superseded by a later clock request")
        if now is not None:
            self._check_reply((check, query), now)

    def _on_clock(self, query) -> None:
        """``Keys.clock``: ClockRequest (the gate) and FlushRequest (the record)."""
        try:
            buf = query.payload.to_bytes() if query.payload is not None else b""
            try:
                req = wire.decode(buf)
                if not isinstance(req, (wire.ClockRequest, wire.FlushRequest, wire.FlightCheckRequest)):
                    raise wire.WireError(f"{type(req).__name__} is not a clock request")
            except wire.WireError as exc:
                self._clock_reply(query, self.lockstep.paused, Result.INVALID, str(exc))
                return
            if isinstance(req, wire.FlushRequest):
                rows = self.recorder.flush() if self.recorder is not None else 0
                query.reply(self.keys.clock, wire.Reply(Result.ACCEPTED, str(rows)).encode())
                query.drop()
                return
            if isinstance(req, wire.FlightCheckRequest):
                self._flight_check(query, req)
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
            running, self._check = self._check, None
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
        if running is not None:
            self._check_reply(running, None, Result.FAILED, "superseded by a later clock request")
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
