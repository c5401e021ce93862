"""Free local ports, for launchers and tests: the one place that asks the kernel for one.

A port is found by binding port 0 and releasing it, so it is free *now*; the
caller binds it soon after (another process may take it meanwhile, which a
launcher reports as a start failure). Everything is on loopback unless told
otherwise.
"""

from __future__ import annotations

import socket

__all__ = ["LOOPBACK", "free_tcp_port", "free_udp_port", "udp_port_free"]

LOOPBACK = "127.0.0.1"


def _free(kind: int, host: str) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def free_tcp_port(host: str = LOOPBACK) -> int:
    """A TCP port free on ``host`` right now (zenoh endpoints)."""
    return _free(socket.SOCK_STREAM, host)


def free_udp_port(host: str = LOOPBACK, avoid: set[int] | None = None) -> int:
    """A UDP port free on ``host`` right now (MAVLink endpoints), not one of ``avoid``."""
    while True:
        port = _free(socket.SOCK_DGRAM, host)
        if not avoid or port not in avoid:
            return port


def udp_port_free(port: int, host: str = LOOPBACK) -> bool:
    """Whether UDP ``port`` can be bound on ``host`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True
