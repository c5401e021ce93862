"""What a protocol part of the adapter is given: a :class:`LinkContext`, not the adapter.

Each part (commands, parameters, the mission protocol, FTP, the telemetry
streams...) receives the same narrow context: the configuration, the
encoder, ``send`` and ``statustext``, the vehicle as last heard, the zenoh
side and a rate-limited log, plus ``send_stream`` (one telemetry stream now,
out of its schedule) and ``bind`` (a callback answering the same ground
station later). Anything else a part needs from another part is handed
to its constructor as an explicit callable by :class:`link.adapter.Adapter`,
the one place that wires the parts together.
"""

from __future__ import annotations

import collections
import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from pymavlink.dialects.v20 import common as M

from link.config import LinkConfig
from link.vehicle import VehicleView

__all__ = ["Address", "Handler", "LinkContext", "RateLimitedLog", "RemoteRequests"]

log = logging.getLogger("link")

#: A UDP peer, as ``recvfrom`` gives it.
Address = tuple[str, int]
#: A message handler: ``handle_<message>(msg, addr)``.
Handler = Callable[[Any, Address], None]


class RemoteRequests(Protocol):
    """The zenoh side as the protocol parts use it: requests to the other processes, streams to the controller."""

    def request(self, payload: bytes, on_done: Callable[[bytes | None, str], None], *, sim: bool = False) -> None:
        """Query the controller (``sim``: the simulator's parameters) with a wire request payload;
        ``on_done(reply_payload | None, error_text)`` runs later on the adapter's thread, answering the asker."""

    def publish_setpoint(self, payload: bytes) -> None:
        """Publish a stream sample for the controller (a wire ``*SetpointMsg``, ``ManualControlMsg``...)."""


class RateLimitedLog:
    """``rlog(key, level, fmt, *args)``: at most one line per ``key`` every ``period`` s, counting the rest."""

    def __init__(self, period: float = 5.0) -> None:
        self.period = period
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = collections.defaultdict(int)

    def __call__(self, key: str, level: int, fmt: str, *args) -> None:
        now = time.monotonic()
        if now - self.last.get(key, -1e9) < self.period:
            self.suppressed[key] += 1
            return
        n = self.suppressed.pop(key, 0)
        self.last[key] = now
        log.log(level, fmt + (f" (+{n} suppressed)" if n else ""), *args)


@dataclass(frozen=True)
class LinkContext:
    """The adapter as a protocol part sees it.

    Parameters
    ----------
    cfg : LinkConfig
        The command line.
    mav : pymavlink MAVLink
        The encoder: ``ctx.mav.<message>_encode(...)`` builds a message to
        :attr:`send`. (Never ``ctx.mav.send``: that would bypass recording
        and the endpoints.)
    send : callable
        ``send(msg)``: pack (and sign), record in the tlog, send to every endpoint.
    statustext : callable
        ``statustext(severity, text)``: a STATUSTEXT (chunked, rate-limited).
    view : VehicleView
        The vehicle as last heard over zenoh.
    remote : RemoteRequests or None
        Requests to the controller and the simulator, streams to the controller; None when there is no
        zenoh side.
    rlog : RateLimitedLog
        The adapter's log, rate-limited per key.
    send_stream : callable
        ``send_stream(name)``: send telemetry stream ``name`` (e.g.
        ``"MISSION_CURRENT"``) now; False when it had nothing to send.
    bind : callable
        ``bind(fn)``: ``fn``, made to answer the same ground station as the
        message being handled now when it runs later (a callback waiting for
        something else): what it sends goes to that asker only, within the
        same answer budget (:mod:`link.endpoints`). Requests through
        ``remote`` are bound already.
    """

    cfg: LinkConfig
    mav: M.MAVLink
    send: Callable[[Any], None]
    statustext: Callable[[int, str], None]
    view: VehicleView
    remote: RemoteRequests | None
    rlog: RateLimitedLog
    send_stream: Callable[[str], bool]
    bind: Callable[[Callable], Callable] = field(default=lambda fn: fn)
