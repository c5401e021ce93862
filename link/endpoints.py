"""Where the adapter's frames go: one MAVLink link per endpoint, answers to the asker only, within a budget.

Endpoints are the configured targets (the ``udpout`` address, then each
``--out``) and the *peers*, addresses that sent a frame the adapter
accepted (with ``--signing-key``, a validly signed one), at most
:data:`MAX_PEERS`, forgotten after :data:`PEER_TIMEOUT_S` of silence. Each
endpoint is a :class:`Link`, as each mavlink instance is in PX4: its own
sequence numbers (a frame sent to one endpoint leaves no gap in another's),
its own signing ``link_id`` (targets 0, 1, ... in order, then peers the
lowest free ids), its own telemetry rates (``SET_MESSAGE_INTERVAL`` and
``REQUEST_DATA_STREAM`` change only the link they came in on,
:mod:`link.streams.scheduler`). The signing clock is shared
(:class:`link.signing_state.SigningState`).

Telemetry goes to every endpoint. An *answer* (anything sent while a
datagram, or a reply to the requests it caused, is being handled: ACKs,
parameter values, mission items, STATUSTEXTs about it, messages it asked
for) goes to the endpoint that asked and to no other, within two limits:

- :data:`ANSWER_MAX_BYTES` of frames per datagram, whatever it holds
  (several frames, a PARAM_REQUEST_LIST whose table comes later...);
- per address a token bucket of :data:`PEER_BURST_BYTES`, refilled at
  :data:`PEER_RATE_BPS` (for :data:`MAX_BUDGETS` addresses, least recently
  heard forgotten first).

What does not fit is dropped and counted (``Stats.answers_dropped``); a
client asks again for what it misses (parameters by index, mission items by
sequence). A log download's LOG_DATA is paced by its own bucket instead
(:mod:`link.handlers.logs`).
"""

from __future__ import annotations

import collections
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as M

from link.context import Address
from link.signing_state import SigningState

__all__ = [
    "Link",
    "Scope",
    "Endpoints",
    "MAX_PEERS",
    "PEER_TIMEOUT_S",
    "ANSWER_MAX_BYTES",
    "PEER_BURST_BYTES",
    "PEER_RATE_BPS",
    "MAX_BUDGETS",
]

MAX_PEERS = 8  # remembered ground stations (answered without being configured)
PEER_TIMEOUT_S = 60.0  # a peer silent this long is forgotten
ANSWER_MAX_BYTES = 16384  # bytes of frames answering one datagram
PEER_BURST_BYTES = 32768  # bytes of answers one address may get at once...
PEER_RATE_BPS = 16384.0  # ...and per second after that
MAX_BUDGETS = 256  # addresses whose answer budget is tracked


@dataclass(eq=False)
class Link:
    """One endpoint: where frames go, packed by its own encoder (sequence, ``link_id``).

    Parameters
    ----------
    addr : (host, port)
        Where its frames are sent.
    link_id : int
        The signing link id of its frames.
    configured : bool
        A target of the command line (never forgotten), not a peer.
    """

    addr: Address
    link_id: int
    configured: bool
    encoder: M.MAVLink = field(repr=False, default=None)  # type: ignore[assignment]
    heard: float = 0.0  # monotonic time of its last accepted frame


@dataclass
class Scope:
    """The datagram being answered: who asked and how many bytes of answer are left."""

    addr: Address
    left: int = ANSWER_MAX_BYTES


class _Bucket:
    """A token bucket of bytes."""

    def __init__(self, now: float) -> None:
        self.tokens = float(PEER_BURST_BYTES)
        self.t = now

    def take(self, n: int, now: float) -> bool:
        self.tokens = min(float(PEER_BURST_BYTES), self.tokens + (now - self.t) * PEER_RATE_BPS)
        self.t = now
        if n > self.tokens:
            return False
        self.tokens -= n
        return True


class Endpoints:
    """The targets and the peers of one adapter, each a :class:`Link`.

    Parameters
    ----------
    targets : list of (host, port)
        The configured destinations, in order (link ids 0, 1, ...).
    sysid, compid : int
        Who the adapter is (the encoders' source).
    signing : SigningState or None
        The signing clock; None: frames are not signed.
    """

    def __init__(self, targets: list[Address], sysid: int, compid: int, signing: SigningState | None) -> None:
        if len(targets) > 200:
            raise ValueError("at most 200 MAVLink targets")
        self.sysid, self.compid, self.signing = sysid, compid, signing
        self.targets: list[Link] = []
        for addr in dict.fromkeys(targets):
            self.targets.append(self._link(addr, len(self.targets), True))
        self._target_of = {t.addr: t for t in self.targets}
        self.peers: collections.OrderedDict[Address, Link] = collections.OrderedDict()
        self._budgets: collections.OrderedDict[Address, _Bucket] = collections.OrderedDict()

    def _link(self, addr: Address, link_id: int, configured: bool) -> Link:
        enc = M.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        if self.signing is not None:
            enc.signing.secret_key = self.signing.key
            enc.signing.sign_outgoing = True
            enc.signing.link_id = link_id
        return Link(addr, link_id, configured, enc)

    # ------------------------------------------------------------- who
    def all(self) -> list[Link]:
        """Every endpoint: the targets, then the peers."""
        return self.targets + list(self.peers.values())

    def link_for(self, addr: Address) -> Link | None:
        """The endpoint at ``addr`` (a target or a remembered peer), or None."""
        return self._target_of.get(addr) or self.peers.get(addr)

    def remember(self, addr: Address, now: float) -> Link:
        """``addr`` sent an accepted frame: its endpoint (a new peer, pushing out the least recent)."""
        t = self._target_of.get(addr)
        if t is not None:
            t.heard = now
            return t
        link = self.peers.get(addr)
        if link is None:
            while len(self.peers) >= MAX_PEERS:
                self.peers.popitem(last=False)
            used = {p.link_id for p in self.peers.values()}
            link_id = next(i for i in range(len(self.targets), 256) if i not in used)
            link = self._link(addr, link_id, False)
            self.peers[addr] = link
        else:
            self.peers.move_to_end(addr)
        link.heard = now
        return link

    def expire(self, now: float) -> None:
        """Forget peers silent for :data:`PEER_TIMEOUT_S`."""
        for addr, link in list(self.peers.items()):
            if now - link.heard > PEER_TIMEOUT_S:
                del self.peers[addr]

    # ------------------------------------------------------------- what
    def pack(self, link: Link, msg) -> bytes:
        """``msg`` as the next frame of ``link`` (signed with the shared clock); :meth:`sent` once it is sent."""
        enc = link.encoder
        if self.signing is not None:
            enc.signing.timestamp = self.signing.next_timestamp()
        return bytes(msg.pack(enc))

    @staticmethod
    def sent(link: Link) -> None:
        """The frame :meth:`pack` made for ``link`` went out: the next one takes the next sequence number."""
        link.encoder.seq = (link.encoder.seq + 1) % 256

    def admit(self, scope: Scope, nbytes: int, now: float | None = None) -> bool:
        """May ``nbytes`` more of answer go to ``scope.addr``? (Takes them from both budgets if so.)"""
        if nbytes > scope.left:
            return False
        now = time.monotonic() if now is None else now
        b = self._budgets.get(scope.addr)
        if b is None:
            b = self._budgets[scope.addr] = _Bucket(now)
            while len(self._budgets) > MAX_BUDGETS:
                self._budgets.popitem(last=False)
        else:
            self._budgets.move_to_end(scope.addr)
        if not b.take(nbytes, now):
            return False
        scope.left -= nbytes
        return True
