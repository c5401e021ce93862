"""The signature check on the adapter's input: the parser that checks, and the log of what it refused.

With ``--signing-key`` every frame must be signed with the key, with a
timestamp after its stream's last (:mod:`link.signing_state`: one stream
table and one clock for the adapter). :class:`SigningParser` is the adapter's
one pymavlink parser with that check wired in; a refused frame is noted, not
handled, and :class:`RefusalLog` counts it by reason in the adapter's
counters and logs it, rate-limited per reason, so a flood
of bad frames costs a line every few seconds. Frames of an unknown message
id, which pymavlink does not check, are checked here
(:meth:`RefusalLog.signed_unknown`).
"""

from __future__ import annotations

import logging

from pymavlink.dialects.v20 import common as M

from link.context import Address
from link.signing_state import Refusal, SigningState, Verdict

__all__ = ["SigningParser", "RefusalLog"]


class RefusalLog:
    """Count and log (rate-limited, per reason) the frames the signature check refused.

    Parameters
    ----------
    stats
        The adapter's counters: ``rejected_signature``, ``unsigned``, ``badly_signed``, ``replayed``, ``too_old``.
    rlog : callable
        The rate-limited log.
    signing : SigningState or None
    """

    def __init__(self, stats, rlog, signing: SigningState | None) -> None:
        self.stats, self.rlog, self.signing = stats, rlog, signing

    def refused(self, r: Refusal, addr: Address) -> None:
        """One refused frame from ``addr``."""
        self.stats.rejected_signature += 1
        v = r.verdict
        if v in (Verdict.UNSIGNED, Verdict.BAD_SIGNATURE):
            if v == Verdict.UNSIGNED:
                self.stats.unsigned += 1
            else:
                self.stats.badly_signed += 1
            self.rlog("signature", logging.WARNING, "refused unsigned or badly signed frame from %s:%d (%s)",
                      *addr, v.value)
            return
        link, sysid, compid = r.stream if r.stream is not None else (-1, -1, -1)
        if v == Verdict.REPLAY:
            self.stats.replayed += 1
            self.rlog("signing-replay", logging.WARNING, "refused replayed signed frame from %s:%d: stream (link %d, "
                      "system %d, component %d) timestamp %d is not after its last, %d (%d replays refused)",
                      *addr, link, sysid, compid, r.timestamp, r.last, self.stats.replayed)
        elif v == Verdict.TOO_OLD:
            self.stats.too_old += 1
            behind = (self.signing.local_timestamp() - r.timestamp) / 1e5 if self.signing is not None else 0.0
            self.rlog("signing-old", logging.WARNING, "refused signed frame from %s:%d: new stream (link %d, system "
                      "%d, component %d) %.1f s behind the vehicle's clock (at most 60 s; %d refused)",
                      *addr, link, sysid, compid, behind, self.stats.too_old)
        else:
            self.rlog("signing-full", logging.WARNING, "refused signed frame from %s:%d: new stream (link %d, system "
                      "%d, component %d) and the stream table is full", *addr, link, sysid, compid)

    def signed_unknown(self, m, addr: Address) -> bool:
        """A frame of an unknown id while signing is on: pymavlink does not check those, so check it here."""
        buf = bytes(m.get_msgbuf())
        assert self.signing is not None
        if len(buf) < 10 or buf[0] != M.PROTOCOL_MARKER_V2 or not buf[2] & M.MAVLINK_IFLAG_SIGNED:
            self.refused(self.signing.refusal(self.signing.note_unsigned(), None, 0, 0), addr)
            return False
        v = self.signing.check(buf, buf[5], buf[6])
        if v != Verdict.OK:
            self.refused(self.signing.refusal(v, buf, buf[5], buf[6]), addr)
            return False
        return True


class SigningParser(M.MAVLink):
    """The adapter's one parser: signatures checked against the adapter's one :class:`SigningState`.

    Refused frames are noted in :attr:`refusals` (pymavlink turns them into
    bad data). Every unsigned frame is refused: PX4 also lets RADIO_STATUS,
    ADSB_VEHICLE and COLLISION in unsigned, and this vehicle handles none of
    them.
    """

    def __init__(self, state: SigningState | None, sysid: int, compid: int) -> None:
        super().__init__(None, srcSystem=sysid, srcComponent=compid)
        self.robust_parsing = True
        self.state = state
        self.refusals: list[Refusal] = []
        self._signed_refused = False
        if state is not None:
            self.signing.secret_key = state.key  # makes pymavlink ask check_signature / the callback
            self.signing.allow_unsigned_callback = self._unsigned

    def check_signature(self, msgbuf, srcSystem: int, srcComponent: int) -> bool:
        assert self.state is not None
        v = self.state.check(msgbuf, srcSystem, srcComponent)
        if v == Verdict.OK:
            return True
        self.refusals.append(self.state.refusal(v, msgbuf, srcSystem, srcComponent))
        self._signed_refused = True  # pymavlink asks the unsigned callback next: not a second refusal
        return False

    def _unsigned(self, mav, msg_id: int) -> bool:
        if self._signed_refused:
            self._signed_refused = False
            return False
        assert self.state is not None
        self.refusals.append(self.state.refusal(self.state.note_unsigned(), None, 0, 0))
        return False
