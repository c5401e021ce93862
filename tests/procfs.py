"""What ``/proc`` says about the sockets a process holds (Linux), for the tests that check links and bindings."""

from __future__ import annotations

import os


def socket_inodes(pid: int | str = "self") -> set[str]:
    """The inode numbers of the sockets open in process ``pid`` (as ``/proc/net/*`` lists them)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return inodes


def udp_rx_queue(pid: int, port: int) -> int | None:
    """Bytes waiting in the receive queue of process ``pid``'s UDP socket on local ``port`` (None: no such socket)."""
    inodes = socket_inodes(pid)
    for proto in ("udp", "udp6"):
        try:
            lines = open(f"/proc/{pid}/net/{proto}").read().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            if f[9] in inodes and int(f[1].rsplit(":", 1)[1], 16) == port:
                return int(f[4].split(":")[1], 16)
    return None
