"""The one zenoh request client: a wire request to a queryable, its first answer, and when the asking is over.

Both processes that ask use it: the MAVLink adapter (``link.remote.Remote``:
commands, missions, parameters, asynchronously, the answer handed to a
callback on its own thread) and the test API (``sitl.api.Vehicle``: clock
requests, status, record flushes, waiting on :attr:`Query.ready`). A zenoh
``get`` calls back once per reply and once more when no reply can come any
more (answered, timed out, nobody there); :class:`Query` keeps the first
good payload, or what went wrong, and sets :attr:`Query.done` at the end.
Nothing here raises into zenoh's threads.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

__all__ = ["Query", "ask"]


class Query:
    """One request in flight (module docstring).

    Attributes
    ----------
    key : str
        Where it was sent.
    what : str
        What was asked (a message name, for error texts).
    deadline : float
        ``time.monotonic()`` after which the asker stops waiting.
    payload : bytes or None
        The first good reply's payload.
    error : str
        Why there is none: ``"<who> not reachable"`` until a reply says otherwise, the answering side's
        error text for an error reply, or the failure of the request itself.
    done : threading.Event
        Set when no reply can come any more.
    ready : threading.Event
        Set as soon as there is an answer: the first good reply, or the end (what a caller that waits
        for the answer alone waits on).
    """

    def __init__(self, key: str, what: str, deadline: float, who: str = "", on_done: Callable | None = None) -> None:
        self.key, self.what, self.deadline, self.who = key, what, deadline, who or key
        self.payload: bytes | None = None
        self.error = f"{self.who} not reachable"
        self.done = threading.Event()
        self.ready = threading.Event()
        self._on_done = on_done

    def on_reply(self, reply) -> None:
        """zenoh: a reply (the first good one is kept)."""
        try:
            if reply.ok is not None:
                if self.payload is None:
                    self.payload = reply.ok.payload.to_bytes()
                    self.ready.set()
            elif self.payload is None:
                self.error = f"{self.who}: " + reply.err.payload.to_bytes().decode("utf-8", "replace")
        except Exception as exc:  # never raise into zenoh
            self.error = f"bad reply: {exc}"

    def on_drop(self) -> None:
        """zenoh: no more replies."""
        self.done.set()
        self.ready.set()
        if self._on_done is not None:
            self._on_done(self)

    def fail(self, why: str) -> None:
        """The request could not be sent: over at once."""
        self.error = why
        self.on_drop()


def ask(session, key: str, payload: bytes, timeout: float, *, wait: float | None = None, what: str = "request",
        who: str = "", on_done: Callable[[Query], None] | None = None) -> Query:
    """Send ``payload`` to the queryable at ``key``; the :class:`Query` its answer comes to.

    ``timeout`` (s, wall) bounds how long zenoh waits for replies, ``wait`` (default ``timeout``) how long
    the asker means to (:attr:`Query.deadline`); ``on_done(query)``, when given, runs (on a zenoh thread)
    when the query is over. A request zenoh refuses is over at once, its ``error`` saying why.
    """
    import zenoh

    q = Query(key, what, time.monotonic() + (timeout if wait is None else wait), who, on_done)
    try:
        session.get(key, zenoh.handlers.Callback(q.on_reply, q.on_drop), payload=payload, timeout=timeout)
    except Exception as exc:
        q.fail(f"request failed: {exc}")
    return q
