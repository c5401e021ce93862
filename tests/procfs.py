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



def net_sockets(pid: int):
    """(proto, local ip, port, TCP state, receive queue bytes) of every inet socket process ``pid`` holds."""
    inodes = socket_inodes(pid)
    for proto in ("tcp", "udp", "tcp6", "udp6"):
        try:
            lines = open(f"/proc/{pid}/net/{proto}").read().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            if f[9] not in inodes:
                continue
            hexip, hexport = f[1].split(":")
            if len(hexip) == 8:
                ip = ".".join(str(int(hexip[i:i + 2], 16)) for i in (6, 4, 2, 0))
            else:
                ip = "::1" if hexip == "00000000000000000000000001000000" else hexip
            yield proto, ip, int(hexport, 16), f[3], int(f[4].split(":")[1], 16)


def udp_rx_queue(pid: int, port: int) -> int | None:
    """Bytes waiting in the receive queue of process ``pid``'s UDP socket on local ``port`` (None: no such socket)."""
    for proto, _, p, _, queued in net_sockets(pid):
        if proto.startswith("udp") and p == port:
            return queued
    return None
