"""MAVLink PX4 speaks that pymavlink's ``common`` dialect (2.4.50) lacks: PROTOCOL_VERSION (300), MAV_RESULT 9.

QGroundControl asks for PROTOCOL_VERSION (MAV_CMD_REQUEST_MESSAGE 300) on
connect and talks MAVLink 1 to a vehicle that does not answer, keeping fence
and rally off; the message moved out of ``common.xml`` into ``standard.xml``,
which pymavlink's generated ``common`` no longer carries. The class below is
built the way mavgen builds the others (wire order, CRC extra from the
field list: 217, as mavgen computes it), so the adapter packs and signs it
like any message.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as M

__all__ = ["MAVLINK_MSG_ID_PROTOCOL_VERSION", "MAVLink_protocol_version_message", "decode_protocol_version",
           "MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME"]

MAVLINK_MSG_ID_PROTOCOL_VERSION = 300
#: MAV_RESULT 9 (common.xml since 2021; not in pymavlink 2.4.50's enum): a COMMAND_INT frame the command does not take.
MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME = 9


class MAVLink_protocol_version_message(M.MAVLink_message):
    """PROTOCOL_VERSION: the MAVLink versions spoken (100 x major + minor) and the spec / library hashes."""

    id = MAVLINK_MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int, spec_version_hash: bytes,
                 library_version_hash: bytes) -> None:
        M.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = bytes(spec_version_hash)[:8].ljust(8, b"\0")
        self.library_version_hash = bytes(library_version_hash)[:8].ljust(8, b"\0")

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        body = self.unpacker.pack(self.version, self.min_version, self.max_version, self.spec_version_hash,
                                  self.library_version_hash)
        return self._pack(mav, self.crc_extra, body, force_mavlink1=force_mavlink1)


def decode_protocol_version(frame: bytes) -> MAVLink_protocol_version_message:
    """The message in a whole MAVLink 2 frame (what pymavlink hands over as ``MAVLink_unknown.data``).

    The frame's CRC is checked with the message's CRC extra; trailing zeros
    MAVLink 2 trimmed from the payload are put back. Raises ValueError.
    """
    from pymavlink.generator.mavcrc import x25crc

    frame = bytes(frame)
    if len(frame) < 12 or frame[0] != M.PROTOCOL_MARKER_V2:
        raise ValueError("not a MAVLink 2 frame")
    n = frame[1]
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    if msgid != MAVLINK_MSG_ID_PROTOCOL_VERSION or len(frame) < 12 + n:
        raise ValueError(f"message {msgid}, not PROTOCOL_VERSION")
    crc = x25crc(frame[1:10 + n])
    crc.accumulate([MAVLink_protocol_version_message.crc_extra])
    if crc.crc != (frame[10 + n] | frame[11 + n] << 8):
        raise ValueError("bad CRC")
    size = MAVLink_protocol_version_message.unpacker.size
    body = frame[10:10 + n].ljust(size, b"\0")[:size]
    return MAVLink_protocol_version_message(*MAVLink_protocol_version_message.unpacker.unpack(body))
