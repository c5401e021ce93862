"""The lockstep's zenoh transport: states out, commands in, the controller's presence.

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

import os
import queue
import threading
import time

from controller.transport.bus import LivelinessWatch
from controller.transport.keys import Keys

__all__ = ["ZenohPeer"]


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
