"""The lockstep scheduler: one control period at a time, never ahead of the controller.

Per control period ``k`` (``control_dt`` of simulated time)::

    publish StateMsg(k, t_k, x_k, t_k+1)   # the plant state at t_k, and when the next one is taken
    wait for CommandMsg(k, t_k, T, tau)    # matched by seq and t; others ignored
    plant.step(T, tau, n = control_dt / plant.dt)

The scheduler knows nothing of zenoh: it talks to a :class:`Peer` (publish a
state payload, receive a command payload with a wall-clock timeout, tell
whether the controller is present). :class:`InMemoryPeer` runs a peer
function in the same thread (tests, and the in-process equivalence check);
``sitl.runtime.zenoh_peer.ZenohPeer`` is the zenoh one.

Faults never reach the plant and never hang the loop silently:

- a payload that is not a valid ``CommandMsg`` (wrong header or length, a
  non-finite value) is rejected and logged (rate-limited), the wait goes on;
- a command for another step (stale, duplicate, from the future) is ignored
  and counted;
- a reply later than ``reply_timeout`` (wall clock) or the peer's liveliness
  token going away puts the plant on *hold*: an event says so at once, the
  state is kept, simulated time stops, and state ``k`` is published again
  every ``republish_period`` until a valid command ``k`` arrives; then an
  event says the run resumes. Holding changes nothing in the trajectory:
  a run with holds is bit-identical to one without.

Wall-clock time is used only to detect a dead or late peer and for pacing
(``speed``); everything the vehicle sees runs on simulated time.

The gate (a clock under a test's control): step ``k`` is integrated only while
``k`` is below a limit (:meth:`Lockstep.allow`, :meth:`Lockstep.pause`,
:meth:`Lockstep.free`; unlimited by default). At the limit the scheduler has
published state ``k`` and received its command, and stands still before
integrating it (:attr:`Lockstep.paused`, ``on_pause(seq, t, payload)`` called
once): simulated time does not move, so whatever a ground station does
meanwhile (an upload, arming) reaches the controller before state ``k + 1``,
whatever the wall clock or the machine's load. A run with pauses is
bit-identical to one without. The step path pays one comparison for it.
``on_limit(seq)``, when set, is asked first at the limit: it may move the
limit on (the clock's own looks, :mod:`sitl.runtime.flight_check`), and the
scheduler then goes on without standing.

The controller's status (a ``StatusMsg``) may come on the command key too,
before the command of the step where it changed: it is handed to
``on_status(payload)`` and the wait goes on (a look of the clock reads it).
"""

from __future__ import annotations

import logging
import dataclasses
import math
import queue
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Protocol

from controller.transport import wire
from controller.model.enums import Severity, SimState

__all__ = ["LockstepConfig", "Lockstep", "Peer", "InMemoryPeer", "parse_command", "CommandVerdict"]

log = logging.getLogger("sitl.runtime.lockstep")

# The command message, decoded without building a dataclass (hot path): the record's own head struct.
_CMD = wire.COMMAND_BODY
_CMD_HEAD = wire.CommandMsg._HEAD
_CMD_LEN = len(_CMD_HEAD) + _CMD.size
_STATUS_HEAD = wire.StatusMsg._HEAD
assert len(wire.CommandMsg(0, 0.0, 0.0, (0.0, 0.0, 0.0)).encode()) == _CMD_LEN


class CommandVerdict:
    """What :func:`parse_command` made of a payload."""

    OK = 0
    GARBAGE = 1  # not a valid CommandMsg
    STALE = 2  # a valid command for an earlier step (or a repeat)
    FUTURE = 3  # a valid command for a step not published yet
    STATUS = 4  # the controller's status (a StatusMsg), not a command: handed on, the wait goes on


def parse_command(payload, seq: int, t: float):
    """Check ``payload`` as the reply to state ``(seq, t)``.

    Returns ``(CommandVerdict.OK, (thrust, (tx, ty, tz)))`` or ``(verdict, reason)``.
    """
    if len(payload) == _CMD_LEN and payload[:4] == _CMD_HEAD:
        s, tc, thrust, tx, ty, tz = _CMD.unpack_from(payload, 4)
        # inf - inf, nan and an overflow all make the sum non-finite
        if not math.isfinite(tc + thrust + tx + ty + tz):
            return CommandVerdict.GARBAGE, "CommandMsg: non-finite value"
        if s == seq:
            if tc != t:
                return CommandVerdict.STALE, f"command for seq {s} answers t={tc!r}, state has t={t!r}"
            return CommandVerdict.OK, (thrust, (tx, ty, tz))
        if s < seq:
            return CommandVerdict.STALE, f"command for seq {s} while waiting for {seq}"
        return CommandVerdict.FUTURE, f"command for seq {s} while waiting for {seq}"
    if payload[:4] == _STATUS_HEAD:
        return CommandVerdict.STATUS, "status"
    try:
        wire.CommandMsg.decode(payload)
    except wire.WireError as exc:
        return CommandVerdict.GARBAGE, str(exc)
    return CommandVerdict.GARBAGE, "CommandMsg: unexpected layout"  # pragma: no cover


class Peer(Protocol):
    """The scheduler's view of the transport."""

    def publish_state(self, payload: bytes) -> None:
        """Send one state payload to the controller."""

    def receive(self, timeout: float) -> bytes | None:
        """The next payload on the command key, or None after ``timeout`` s (wall) or a wake-up.

        None only means "look at the clocks and the peer again": it may come
        early (a liveliness change or :meth:`wake`).
        """

    @property
    def peer_present(self) -> bool | None:
        """Whether the controller's liveliness token exists (None: cannot tell)."""

    def wake(self) -> None:
        """Make a blocked :meth:`receive` return None soon (any thread)."""


@dataclass(frozen=True)
class LockstepConfig:
    control_dt: float = 0.002  # s, simulated: one state/command exchange per period
    speed: float = 0.0  # 0: as fast as lockstep allows; 1: wall clock; s: s times wall clock
    reply_timeout: float = 0.25  # s, wall: a reply later than this puts the plant on hold
    republish_period: float = 0.1  # s, wall: while held, state k is published again this often
    max_lag: float = 0.25  # s, wall: when pacing falls further behind, the pacing clock restarts

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError("control_dt must be positive")
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError("speed must be >= 0 (0: as fast as possible)")
        if not (self.reply_timeout > 0 and self.republish_period > 0):
            raise ValueError("timeouts must be positive")


class _Counter:
    """Counts one kind of rejected payload; logs the first few and then every 1000th."""

    def __init__(self, what: str, level: int) -> None:
        self.what = what
        self.level = level
        self.n = 0

    def hit(self, reason: str) -> None:
        self.n += 1
        if self.n <= 5 or self.n % 1000 == 0:
            log.log(self.level, "%s #%d ignored: %s", self.what, self.n, reason)


class Lockstep:
    """Runs ``plant`` in lockstep with a controller behind ``peer``.

    Parameters
    ----------
    plant : sitl.physics.plant.Plant or sitl.physics.world.World
        Stepped ``round(control_dt / plant.dt)`` RK4 steps per control period;
        a plant with an ``encode_state`` (a World with sensors) makes the state payload.
    peer : Peer
        The transport to the controller.
    config : LockstepConfig
    on_event : callable(Severity, str), optional
        Hold, resume and fault notices (called from the scheduler's thread).
    recorder : callable(seq, t, x, on_ground, thrust, torque), optional
        Called once per integrated period with the state that was published
        and the command that was applied.
    clock, sleep : callables
        Wall clock (s) and sleep, for pacing and timeouts.
    """

    def __init__(
        self,
        plant,
        peer: Peer,
        config: LockstepConfig = LockstepConfig(),
        *,
        on_event: Callable[[Severity, str], None] | None = None,
        recorder: Callable | None = None,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        n_sub = round(config.control_dt / plant.dt)
        if n_sub < 1 or abs(n_sub * plant.dt - config.control_dt) > 1e-9 * config.control_dt:
            raise ValueError(f"control_dt {config.control_dt} is not a multiple of plant.dt {plant.dt}")
        self.plant = plant
        self.peer = peer
        self.config = config
        self.n_sub = n_sub
        # a plant with sensors (sitl.physics.world.World) sends its samples with the state
        self._encode = getattr(plant, "encode_state", wire.encode_state)
        self._on_event = on_event
        self.recorder = recorder
        self._clock = clock
        self._sleep = sleep
        self.seq = 0  # the next control period to publish
        self.state = SimState.WAITING_CONTROLLER
        self.hold_reason = "waiting for a controller"
        self.holds = 0  # times the plant was put on hold after running
        self.garbage = _Counter("malformed command", logging.ERROR)
        self.stale = _Counter("stale or duplicate command", logging.WARNING)
        self.future = _Counter("command from the future", logging.WARNING)
        self._stopped = False
        self._wall0 = None  # pacing origin (wall s) and its simulated time
        self._t0 = 0.0
        self._started = False
        self.first_run_wall: float | None = None  # clock() when the first command arrived
        self.first_run_t: float | None = None  # simulated time then
        # the gate (module docstring): step seq is integrated only while seq < _limit
        self._limit: float = math.inf
        self._gate = threading.Condition()
        self.paused = False  # standing at the gate (state seq answered, not integrated)
        self.on_pause: Callable[[int, float, bytes], None] | None = None
        self.on_limit: Callable[[int], bool] | None = None  # at the limit, first: True if it moved the limit on
        self.on_status: Callable[[bytes], None] | None = None  # the controller's StatusMsg, as it comes

    # ------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.plant.t

    def stop(self) -> None:
        """Make :meth:`step` / :meth:`run` return as soon as possible (any thread)."""
        self._stopped = True
        self.peer.wake()
        with self._gate:
            self._gate.notify_all()

    # ------------------------------------------------------------------ the gate
    def allow(self, steps: int) -> int:
        """Integrate ``steps`` more control periods from the step at the gate (or the next one), then stand still.

        Returns the step the clock will stand at (any thread).
        """
        with self._gate:
            self._limit = self.seq + max(int(steps), 0)
            self._gate.notify_all()
            return int(self._limit)

    def allow_to(self, seq: int) -> int:
        """Integrate up to step ``seq`` (not before the step at the gate), then stand still; returns the step."""
        with self._gate:
            self._limit = max(int(seq), self.seq)
            self._gate.notify_all()
            return int(self._limit)

    def pause(self) -> int:
        """Stand still at the next control period; returns the step it will stand at (any thread)."""
        with self._gate:
            self._limit = self.seq
            self._gate.notify_all()
            return self.seq

    def free(self) -> None:
        """Run on without a limit (any thread)."""
        with self._gate:
            self._limit = math.inf
            self._gate.notify_all()

    @property
    def limit(self) -> float:
        """The step the clock stands still at (``inf``: none)."""
        return self._limit

    def set_speed(self, speed: float) -> None:
        """Pace at ``speed`` from now on (0: as fast as lockstep allows)."""
        self.config = dataclasses.replace(self.config, speed=float(speed))
        self._wall0 = None

    def _wait_gate(self, seq: int, t: float, payload: bytes) -> bool:
        """Stand still before integrating step ``seq`` until the limit moves past it; False if stopped."""
        with self._gate:
            if seq < self._limit:
                return True
            if self.on_limit is not None and self.on_limit(seq) and seq < self._limit:
                return True  # a look that moved the limit on: no standing still
            self.paused = True
        try:
            if self.on_pause is not None:
                self.on_pause(seq, t, payload)
            with self._gate:
                while seq >= self._limit and not self._stopped:
                    self._gate.wait(0.5)
        finally:
            self.paused = False
            self._wall0 = None  # restart pacing from here
        return not self._stopped

    def _event(self, severity: Severity, text: str) -> None:
        log.log(logging.WARNING if severity <= Severity.WARNING else logging.INFO, "%s", text)
        if self._on_event is not None:
            self._on_event(severity, text)

    # ------------------------------------------------------------------
    def run(self, duration: float | None = None, steps: int | None = None) -> int:
        """Run ``steps`` periods, or ``round(duration / control_dt)``, or until :meth:`stop`.

        Returns the number of periods integrated.
        """
        if steps is None and duration is not None:
            steps = int(round(duration / self.config.control_dt))
        done = 0
        step = self.step
        while steps is None or done < steps:
            if not step():
                break
            done += 1
        return done

    def step(self) -> bool:
        """One control period; False if stopped before the command came."""
        plant = self.plant
        seq = self.seq
        t = float(plant.t)
        x = plant.x
        on_ground = plant.on_ground
        payload = self._encode(seq, t, x, on_ground, float(plant.t_after(self.n_sub)))
        if self.config.speed > 0:
            self._pace(t)
        cmd = self._exchange(seq, t, payload)
        if cmd is None:
            return False
        if seq >= self._limit and not self._wait_gate(seq, t, payload):
            return False
        thrust, torque = cmd
        if self.recorder is not None:
            self.recorder(seq, t, x, on_ground, thrust, torque)
        plant.step(thrust, torque, self.n_sub)
        self.seq = seq + 1
        return True

    # ------------------------------------------------------------------
    def _pace(self, t: float) -> None:
        now = self._clock()
        if self._wall0 is None:
            self._wall0, self._t0 = now, t
            return
        delay = self._wall0 + (t - self._t0) / self.config.speed - now
        if delay > 0:
            self._sleep(delay)
        elif delay < -self.config.max_lag:
            self._wall0, self._t0 = now, t  # cannot keep up: do not race to catch up

    def _exchange(self, seq: int, t: float, payload: bytes):
        """Publish state ``seq`` and wait for its command; holds the plant as needed."""
        peer = self.peer
        cfg = self.config
        clock = self._clock
        if self._stopped:
            return None
        if self.state != SimState.RUNNING:
            return self._hold(seq, t, payload, None)
        if peer.peer_present is False:
            return self._hold(seq, t, payload, "controller lost (liveliness token gone)")
        peer.publish_state(payload)
        deadline = clock() + cfg.reply_timeout
        receive = peer.receive
        while True:
            remaining = deadline - clock()
            if remaining <= 0:
                return self._hold(seq, t, payload, f"controller reply late (> {cfg.reply_timeout:g} s wall)")
            got = receive(remaining)
            if got is None:
                if self._stopped:
                    return None
                if peer.peer_present is False:
                    return self._hold(seq, t, payload, "controller lost (liveliness token gone)")
                continue
            verdict, value = parse_command(got, seq, t)
            if verdict == CommandVerdict.OK:
                return value
            self._reject(verdict, value, got)

    def _reject(self, verdict: int, reason: str, payload: bytes) -> None:
        if verdict == CommandVerdict.STATUS:
            if self.on_status is not None:
                self.on_status(payload)
        elif verdict == CommandVerdict.GARBAGE:
            self.garbage.hit(reason)
        elif verdict == CommandVerdict.STALE:
            self.stale.hit(reason)
        else:
            self.future.hit(reason)

    def _hold(self, seq: int, t: float, payload: bytes, reason: str | None):
        """Keep the plant as it is until a valid command ``seq`` arrives (or stop)."""
        peer = self.peer
        cfg = self.config
        clock = self._clock
        if reason is not None and self.state == SimState.RUNNING:
            self.state = SimState.WAITING_CONTROLLER
            self.hold_reason = reason
            self.holds += 1
            self._event(Severity.WARNING, f"{reason}: holding the vehicle at t={t:.3f} s (step {seq})")
        elif not self._started and self.hold_reason:
            self._event(Severity.INFO, f"{self.hold_reason} (t={t:.3f} s)")
            self.hold_reason = ""  # said once
        self._started = True
        present = peer.peer_present
        next_pub = clock()
        while not self._stopped:
            now = clock()
            if now >= next_pub:
                peer.publish_state(payload)
                next_pub = now + cfg.republish_period
            got = peer.receive(max(next_pub - now, 0.0))
            p = peer.peer_present
            if p is not present:
                if p is False and self.state == SimState.WAITING_CONTROLLER and present is not None:
                    self._event(Severity.WARNING, f"controller lost (liveliness token gone) at t={t:.3f} s")
                present = p
                if p:
                    next_pub = clock()  # a controller appeared: give it the state now
            if got is None:
                continue
            verdict, value = parse_command(got, seq, t)
            if verdict == CommandVerdict.OK:
                self._resume(seq, t)
                return value
            self._reject(verdict, value, got)
        return None

    def _resume(self, seq: int, t: float) -> None:
        was_running = self.holds > 0
        self.state = SimState.RUNNING
        self.hold_reason = ""
        self._wall0 = None  # restart pacing from here
        if was_running:
            self._event(Severity.NOTICE, f"controller answering again: resuming at t={t:.3f} s (step {seq})")
        else:
            self.first_run_wall, self.first_run_t = self._clock(), t
            self._event(Severity.INFO, f"controller connected: running from t={t:.3f} s")


class InMemoryPeer:
    """A peer that calls ``respond(state_payload)`` in the scheduler's own thread.

    ``respond`` returns the payloads the controller would send back (``None``,
    one ``bytes`` or an iterable of them: nothing, a reply, or duplicates and
    garbage). ``present`` plays the liveliness token; :meth:`inject` queues a
    payload as if someone published it on the command key.
    """

    def __init__(self, respond: Callable[[bytes], bytes | Iterable[bytes] | None]) -> None:
        self.respond = respond
        self.present: bool | None = True
        self.published = 0
        self._q: queue.SimpleQueue = queue.SimpleQueue()

    @property
    def peer_present(self) -> bool | None:
        return self.present

    def publish_state(self, payload: bytes) -> None:
        self.published += 1
        if self.present is False:
            return  # nobody is listening
        out = self.respond(payload)
        if out is None:
            return
        if isinstance(out, (bytes, bytearray)):
            self._q.put(bytes(out))
        else:
            for o in out:
                self._q.put(bytes(o))

    def inject(self, payload: bytes | None) -> None:
        self._q.put(payload)

    def receive(self, timeout: float) -> bytes | None:
        try:
            return self._q.get(timeout=max(timeout, 0.0))
        except queue.Empty:
            return None

    def wake(self) -> None:
        self._q.put(None)
