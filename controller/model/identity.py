"""What the vehicle says it is: the PX4 release it follows, this project's version, the software hash.

One source for every place the vehicle names its software: AUTOPILOT_VERSION
on the MAVLink side (:mod:`link.handlers.commands`) and the info keys of its
flight logs (``ver_sw_release``, ``ver_sw``: :mod:`controller.flightlog`).
"""

from __future__ import annotations

import hashlib
from importlib import metadata

__all__ = ["PX4_VERSION", "sw_version", "project_version", "software_hash"]

#: The PX4 release whose behaviour (modes, parameters, failsafes, messages, logs) this vehicle follows.
PX4_VERSION = (1, 15, 4)


def sw_version(major: int, minor: int, patch: int, kind: int = 255) -> int:
    """PX4's version word (AUTOPILOT_VERSION, ULog ``ver_sw_release``):
    ``major << 24 | minor << 16 | patch << 8 | type`` (255: official release)."""
    return (major & 0xFF) << 24 | (minor & 0xFF) << 16 | (patch & 0xFF) << 8 | (kind & 0xFF)


def project_version() -> tuple[int, int, int]:
    """This package's (major, minor, patch); (0, 0, 0) when it is not installed."""
    try:
        text = metadata.version("vtol-sitl")
    except metadata.PackageNotFoundError:
        return (0, 0, 0)
    parts = [int("".join(c for c in p if c.isdigit()) or 0) for p in text.split(".")[:3]]
    return tuple((parts + [0, 0, 0])[:3])


def software_hash() -> bytes:
    """The 20 bytes standing for a git hash where PX4 puts its own: sha1 of ``"vtol-sitl X.Y.Z"``.

    AUTOPILOT_VERSION's ``flight_custom_version`` is its first 8 bytes, a log's
    ``ver_sw`` its hex string.
    """
    return hashlib.sha1(b"vtol-sitl %d.%d.%d" % project_version()).digest()
