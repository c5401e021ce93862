"""The adapter's zenoh side: what it hears from the simulator and controller, and its requests.

Everything arriving over zenoh lands in bounded zenoh ring channels (the
500 Hz state keeps only the latest sample), which the adapter's single
thread polls; nothing here grows without a limit. Requests to the
controller (``Keys.request`` queries, made by the one request client,
:func:`controller.transport.query.ask`) are asynchronous: :meth:`Remote.request`
returns at once and the answer is delivered to a callback on the adapter's
thread by :meth:`Remote.poll`, so a slow or dead controller never stalls
telemetry. A socket pair wakes the adapter's ``select`` when an answer lands.
"""

from __future__ import annotations

import collections
import logging
import socket
import threading
from dataclasses import dataclass, field
from typing import Callable

import zenoh

from controller.transport import wire
from controller.transport.bus import BusConfig, open_session
from controller.transport.keys import Keys
from controller.transport.query import Query, ask

__all__ = ["Remote", "Liveliness", "MAX_INFLIGHT"]

log = logging.getLogger("link.remote")

#: At most this many requests in flight; more are answered "busy" at once.
MAX_INFLIGHT = 32


@dataclass
class Liveliness:
    """Whether each peer process holds its liveliness token."""

    controller: bool = False
    sim: bool = False
    controller_seen: bool = False  # ever alive (distinguishes "not yet" from "lost")
    sim_seen: bool = False
    changes: list[tuple[str, bool]] = field(default_factory=list)  # drained by the adapter


class _AnyState:
    """Decodes what the simulator publishes on ``Keys.telemetry``: a ``StateMsg`` or a ``SensedStateMsg``."""

    @staticmethod
    def decode(buf):
        msg = wire.decode(buf)
        if not isinstance(msg, (wire.StateMsg, wire.SensedStateMsg)):
            raise wire.WireError(f"{type(msg).__name__} is not a state")
        return msg


class Remote:
    """Zenoh session of the MAVLink adapter for one vehicle."""

    def __init__(self, cfg: BusConfig, keys: Keys, *, request_timeout: float = 2.0) -> None:
        self.keys = keys
        self.request_timeout = float(request_timeout)
        self.session = open_session(cfg)
        ring = zenoh.handlers.RingChannel
        self._state_sub = self.session.declare_subscriber(keys.telemetry, ring(1))
        self._estimate_sub = self.session.declare_subscriber(keys.estimate, ring(1))
        self._status_sub = self.session.declare_subscriber(keys.status, ring(16))
        self._sim_sub = self.session.declare_subscriber(keys.sim, ring(4))
        self._event_sub = self.session.declare_subscriber(keys.event, ring(128))
        self._battery_sub = self.session.declare_subscriber(keys.battery, ring(1))
        self._setpoint_pub = self.session.declare_publisher(keys.setpoint)
        lv = self.session.liveliness()
        self._alive_sub = lv.declare_subscriber(f"{keys.prefix}/alive/*", history=True, handler=ring(64))
        self._token = lv.declare_token(keys.alive("link"))
        self.alive = Liveliness()
        self.decode_errors = 0
        # Finished requests: (callback, payload or None, error text). Appended by zenoh threads.
        self._done: collections.deque = collections.deque()
        self._inflight = 0
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)

    # ------------------------------------------------------------------ input
    def wake_fd(self) -> socket.socket:
        """Readable when a request finished (for ``select``)."""
        return self._wake_r

    def latest_state(self) -> wire.StateMsg | wire.SensedStateMsg | None:
        """The newest plant state since the last call (with the sensor samples when the simulator has
        sensors), or None."""
        return self._drain_latest(self._state_sub, _AnyState)

    def latest_estimate(self) -> wire.EstimatorStatusMsg | None:
        """The controller's newest estimator report since the last call (when it flies on one), or None."""
        return self._drain_latest(self._estimate_sub, wire.EstimatorStatusMsg)

    def statuses(self) -> list[wire.StatusMsg]:
        return self._drain_all(self._status_sub, wire.StatusMsg)

    def sim_statuses(self) -> list[wire.SimStatusMsg]:
        return self._drain_all(self._sim_sub, wire.SimStatusMsg)

    def events(self) -> list[wire.EventMsg]:
        return self._drain_all(self._event_sub, wire.EventMsg)

    def battery(self) -> wire.BatteryMsg | None:
        """The newest battery record since the last call, or None."""
        return self._drain_latest(self._battery_sub, wire.BatteryMsg)

    def poll_liveliness(self) -> list[tuple[str, bool]]:
        """Liveliness changes since the last call: (role, alive)."""
        out = []
        while True:
            s = self._alive_sub.try_recv()
            if s is None:
                break
            role = str(s.key_expr).rsplit("/", 1)[-1]
            up = s.kind == zenoh.SampleKind.PUT
            if role == "controller":
                if self.alive.controller != up:
                    out.append((role, up))
                self.alive.controller = up
                self.alive.controller_seen |= up
            elif role == "sim":
                if self.alive.sim != up:
                    out.append((role, up))
                self.alive.sim = up
                self.alive.sim_seen |= up
        return out

    def _drain_latest(self, sub, cls):
        last = None
        while True:
            s = sub.try_recv()
            if s is None:
                break
            last = s
        if last is None:
            return None
        try:
            return cls.decode(last.payload.to_bytes())
        except wire.WireError as exc:
            self.decode_errors += 1
            log.debug("dropped %s: %s", cls.__name__, exc)
            return None

    def _drain_all(self, sub, cls):
        out = []
        while True:
            s = sub.try_recv()
            if s is None:
                return out
            try:
                out.append(cls.decode(s.payload.to_bytes()))
            except wire.WireError as exc:
                self.decode_errors += 1
                log.debug("dropped %s: %s", cls.__name__, exc)

    # --------------------------------------------------------------- requests
    def request(self, payload: bytes, on_done: Callable[[bytes | None, str], None], *, sim: bool = False) -> None:
        """Query ``Keys.request`` (``sim``: the simulator's ``Keys.sim_params``);
        ``on_done(reply_bytes | None, error)`` runs later in :meth:`poll`."""
        who = "simulator" if sim else "controller"
        with self._lock:
            if self._inflight >= MAX_INFLIGHT:
                self._done.append((on_done, None, "busy: too many requests in flight"))
                self._wake()
                return
            self._inflight += 1

        def over(q: Query) -> None:
            with self._lock:
                self._inflight -= 1
            self._done.append((on_done, q.payload, "" if q.payload is not None else q.error))
            self._wake()

        ask(self.session, self.keys.sim_params if sim else self.keys.request, payload, self.request_timeout,
            who=who, on_done=over)

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"\x01")
        except (BlockingIOError, OSError):
            pass  # already awake

    def poll(self) -> None:
        """Deliver finished requests to their callbacks (adapter thread)."""
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        while self._done:
            cb, payload, err = self._done.popleft()
            cb(payload, err)

    def publish_setpoint(self, payload: bytes) -> None:
        """A stream sample for the controller on ``Keys.setpoint`` (offboard setpoints, sticks, GCS heartbeats)."""
        self._setpoint_pub.put(payload)

    def publish_event(self, ev: wire.EventMsg) -> None:
        self.session.put(self.keys.event, ev.encode())

    def close(self) -> None:
        try:
            self._token.undeclare()
        except Exception:
            pass
        try:
            self.session.close()
        except Exception:
            pass
        self._wake_r.close()
        self._wake_w.close()
