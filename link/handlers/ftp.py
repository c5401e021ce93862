"""MAVLink FTP: not supported; every request gets a NAK, so MAVProxy falls back to the parameter protocol at once.

Unanswered, MAVProxy waits about 11 s for FTP before asking for parameters
with PARAM_REQUEST_LIST; a NAK costs it about 1 s.
"""

from __future__ import annotations

from link.context import Address, LinkContext

__all__ = ["Ftp"]

OP_ACK, OP_NAK = 128, 129
OPENS = (4, 6, 7, 9, 11)  # OpenFileRO, CreateFile, WriteFile, CreateDirectory, OpenFileWO: "file not found"
ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 7, 10


class Ftp:
    """The FILE_TRANSFER_PROTOCOL handler."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx

    def handle_file_transfer_protocol(self, m, addr: Address) -> None:
        """A NAK for every request (FileNotFound for opens, UnknownCommand otherwise)."""
        payload = bytes(m.payload)
        if len(payload) < 12:
            return
        seq = payload[0] | payload[1] << 8
        session, opcode = payload[2], payload[3]
        if opcode in (OP_ACK, OP_NAK):  # an answer, not a request
            return
        # FTP payload header (seq, session, opcode, size, req_opcode, burst_complete, padding, offset),
        # then data[0] = the error code.
        err = ERR_FILE_NOT_FOUND if opcode in OPENS else ERR_UNKNOWN_COMMAND
        reply = bytearray(251)
        nseq = (seq + 1) & 0xFFFF
        reply[0], reply[1], reply[2], reply[3] = nseq & 0xFF, nseq >> 8, session, OP_NAK
        reply[4], reply[5] = 1, opcode
        reply[12] = err
        ctx = self.ctx
        ctx.send(ctx.mav.file_transfer_protocol_encode(0, m.get_srcSystem(), m.get_srcComponent(), list(reply)))
