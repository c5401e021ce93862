"""The link's own messages: HEARTBEAT (from ground stations), PING and TIMESYNC requests."""

from __future__ import annotations

import time

from link.context import Address, LinkContext

__all__ = ["System"]


class System:
    """HEARTBEAT, PING and TIMESYNC handlers."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx

    def handle_heartbeat(self, m, addr: Address) -> None:
        """A ground station's heartbeat: nothing to do beyond remembering the peer (the adapter does)."""

    def handle_ping(self, m, addr: Address) -> None:
        """PING with target 0 is a request: answer it to the sender."""
        if m.target_system == 0 and m.target_component == 0:
            self.ctx.send(self.ctx.mav.ping_encode(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))

    def handle_timesync(self, m, addr: Address) -> None:
        """TIMESYNC request (tc1 == 0): answer with our clock in ns."""
        if m.tc1 == 0:
            self.ctx.send(self.ctx.mav.timesync_encode(time.monotonic_ns(), m.ts1))
