"""The state folder: where a process keeps what must outlive it (``--state-dir``).

Two things live there: the zenoh credential the three processes share
(:mod:`controller.transport.access`, ``zenoh.credential``) and the MAVLink
adapter's signing clock and stream table (:mod:`link.signing_state`). PX4
keeps its equivalent (the signing key and timestamp,
``mavlink/mavlink-signing-key.bin``) on its storage card, in a folder only
its own user can enter; here the default is the per-user state folder of
the XDG base-directory rule, ``$XDG_STATE_HOME/vtol-sitl`` (else
``~/.local/state/vtol-sitl``), made owner-only (0700) like ``~/.ssh``.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["StateDirError", "default_state_dir", "private_dir", "check_private_file"]

APP = "vtol-sitl"


class StateDirError(OSError):
    """The state folder or a file in it cannot be used safely (one line for the user)."""


def default_state_dir() -> Path:
    """``$XDG_STATE_HOME/vtol-sitl``, else ``~/.local/state/vtol-sitl`` (not created here)."""
    base = os.environ.get("XDG_STATE_HOME")
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".local" / "state"
    return root / APP


def private_dir(path: str | os.PathLike) -> Path:
    """``path`` as a folder that exists and that no other user may write into (created 0700).

    An existing folder writable by group or others (without the sticky bit of
    ``/tmp``), or owned by another user, is refused: someone else could swap
    the files in it.
    """
    p = Path(path)
    try:
        p.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = p.stat()
    except OSError as exc:
        raise StateDirError(f"state folder {p}: {exc.strerror or exc}") from exc
    _ours(st, p, "state folder", stat.S_ISDIR, "a folder")
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        raise StateDirError(f"state folder {p} is writable by other users (mode {stat.S_IMODE(st.st_mode):04o}): "
                            f"chmod 700 {p}")
    return p


def _ours(st: os.stat_result, path: Path, what: str, kind, kind_name: str) -> None:
    if not kind(st.st_mode):
        raise StateDirError(f"{what} {path}: not {kind_name}")
    if st.st_uid != os.geteuid():
        raise StateDirError(f"{what} {path} belongs to another user (uid {st.st_uid})")


def check_private_file(path: Path, what: str) -> os.stat_result:
    """Stat ``path`` and refuse it unless it is a regular file of ours that only we can read (0600)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise StateDirError(f"{what} {path}: {exc.strerror or exc}") from exc
    _ours(st, path, what, stat.S_ISREG, "a regular file")
    if st.st_mode & 0o077:
        raise StateDirError(f"{what} {path} is open to other users (mode {stat.S_IMODE(st.st_mode):04o}): "
                            f"chmod 600 {path}")
    return st
