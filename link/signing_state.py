"""The adapter's MAVLink 2 signing state: one stream table, one clock, kept in the state folder.

The rules are the MAVLink guide's (*Message signing*, "Accepting signed
packets" and "Timestamp handling") as PX4 applies them
(``src/modules/mavlink/mavlink_sign_control.cpp``, the mavlink C library's
``mavlink_signature_check``):

- a frame is verified first (``sha256(key + frame without its last 6
  bytes)``, first 48 bits), then its timestamp; a bad signature changes
  nothing (pymavlink's own check records the timestamp before it verifies, so
  a forged frame with a huge timestamp would lock a stream out);
- timestamps are tracked per *stream*, ``(link id, system id, component id)``,
  in **one table for the whole adapter**, whatever address or port a frame
  comes from (PX4: ``global_mavlink_signing_streams``, shared by every mavlink
  instance): a frame whose timestamp is not after its stream's last is a
  replay and is refused;
- a stream not in the table is accepted only if its timestamp is at most one
  minute behind the vehicle's clock (:data:`NEW_STREAM_WINDOW`); when the table
  is full (:data:`MAX_STREAMS`, the C library has 16) the stalest stream is
  dropped if it is itself more than a minute behind (its frames would be
  refused as too old anyway), else the new stream is refused, as the C
  library does;
- the vehicle's clock (the timestamp of its next signed frame) is the larger
  of the wall clock, one tick after the last timestamp it sent, and the newest
  accepted incoming timestamp.

Persistence (PX4 keeps key and timestamp in ``mavlink/mavlink-signing-key.bin``
on its storage, 0600, replaced atomically; here the key stays in the
``--signing-key`` file and only a fingerprint of it is kept): the clock *and
the stream table* are written to a JSON file in the state folder
(``mavlink-signing-<vehicle>-<sysid>.json``, 0600, written aside and renamed
into place) whenever an accepted frame changed the table, at most once per
adapter loop iteration, the clock at least every :data:`CLOCK_SAVE_S`, and at
exit. On start the table comes back (so an old frame is refused after a
restart too: PX4 keeps its table in memory only) and the clock is at least
the stored one plus :data:`RESTART_MARGIN` (what may have been sent after the
last save). A state file made with another key keeps only its clock.
"""

from __future__ import annotations

import collections
import enum
import hashlib
import hmac
import json
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path

from controller.transport.statedir import StateDirError, check_private_file, private_dir

__all__ = [
    "SigningState",
    "SigningStateError",
    "SignatureVerdict",
    "Refusal",
    "SIGNING_EPOCH",
    "NEW_STREAM_WINDOW",
    "MAX_STREAMS",
    "state_file_name",
    "timestamp_now",
]

SIGNING_EPOCH = 1420070400  # s, 2015-01-01 00:00 UTC: signing timestamps count 10 us ticks from here
TICKS_PER_S = 100_000  # one tick is 10 us
NEW_STREAM_WINDOW = 60 * TICKS_PER_S  # ticks: a new stream may be at most one minute behind the vehicle's clock
MAX_STREAMS = 64  # streams remembered (link id, system, component)
CLOCK_SAVE_S = 10.0  # s, the clock is written at least this often while it moves
RESTART_MARGIN = int((CLOCK_SAVE_S + 1.0) * TICKS_PER_S)  # ticks added to the stored clock on start
STATE_VERSION = 1


class SigningStateError(StateDirError):
    """The state file cannot be read or written (one line for the user)."""


class SignatureVerdict(enum.Enum):
    """What the signing check made of one frame."""

    OK = "accepted"
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "badly signed"
    REPLAY = "replayed"  # not newer than its stream's last timestamp
    TOO_OLD = "too old"  # a new stream more than a minute behind the vehicle's clock
    TABLE_FULL = "stream table full"


@dataclass(frozen=True)
class Refusal:
    """A refused frame: why, its stream ``(link id, system, component)``, its timestamp and the stream's last."""

    verdict: SignatureVerdict
    stream: tuple[int, int, int] | None
    timestamp: int | None
    last: int | None


def timestamp_now() -> int:
    """The wall clock in signing ticks (10 us since 2015-01-01)."""
    return int((time.time() - SIGNING_EPOCH) * TICKS_PER_S)


def state_file_name(vehicle: str, sysid: int) -> str:
    """The state file of one vehicle in a state folder."""
    return f"mavlink-signing-{vehicle}-{int(sysid)}.json"


def _key_id(key: bytes) -> str:
    """A fingerprint of the key that gives nothing of it away (to tell a state file of another key)."""
    return hmac.new(key, b"vtol-sitl signing state", hashlib.sha256).hexdigest()[:16]


class SigningState:
    """The one signing stream table and clock of an adapter.

    Parameters
    ----------
    key : bytes
        The 32-byte secret key.
    path : Path or None
        The state file (None: kept in memory only).
    """

    def __init__(self, key: bytes, path: str | os.PathLike | None = None) -> None:
        self.key = bytes(key)
        self.key_id = _key_id(self.key)
        self.path = Path(path) if path is not None else None
        self.streams: collections.OrderedDict[tuple[int, int, int], int] = collections.OrderedDict()
        self.timestamp = timestamp_now()  # the last timestamp sent or accepted
        self.counts: dict[SignatureVerdict, int] = {v: 0 for v in SignatureVerdict}
        self._dirty = False  # the table changed since the file was written
        self._saved_ts = 0
        self._saved_at = time.monotonic()
        self.restored_streams = 0
        self.restored = False  # the state file was there
        if self.path is not None:
            self._load()

    # ------------------------------------------------------------ the clock
    def local_timestamp(self) -> int:
        """The vehicle's clock now: the wall clock, or the last timestamp used if that is ahead."""
        return max(self.timestamp, timestamp_now())

    def next_timestamp(self) -> int:
        """The timestamp of the next signed frame sent (strictly after every earlier one)."""
        self.timestamp = max(self.timestamp + 1, timestamp_now())
        return self.timestamp

    # ------------------------------------------------------------ the check
    def check(self, frame: bytes | bytearray, sysid: int, compid: int) -> SignatureVerdict:
        """Verify one signed MAVLink 2 frame (whole, signature included) from ``sysid``/``compid``."""
        frame = bytes(frame)
        if len(frame) < 10 + 2 + 13:
            return self._count(SignatureVerdict.BAD_SIGNATURE)
        expect = hashlib.sha256(self.key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(expect, frame[-6:]):
            return self._count(SignatureVerdict.BAD_SIGNATURE)
        stream = (frame[-13], int(sysid), int(compid))
        ts = int.from_bytes(frame[-12:-6], "little")
        last = self.streams.get(stream)
        if last is not None:
            if ts <= last:
                return self._count(SignatureVerdict.REPLAY)
        else:
            local = self.local_timestamp()
            if ts + NEW_STREAM_WINDOW < local:
                return self._count(SignatureVerdict.TOO_OLD)
            if len(self.streams) >= MAX_STREAMS:
                stalest = min(self.streams, key=self.streams.__getitem__)
                if self.streams[stalest] + NEW_STREAM_WINDOW >= local:
                    return self._count(SignatureVerdict.TABLE_FULL)
                del self.streams[stalest]
        self.streams[stream] = ts
        self.streams.move_to_end(stream)
        self.timestamp = max(self.timestamp, ts)
        self._dirty = True
        return self._count(SignatureVerdict.OK)

    def refusal(self, verdict: SignatureVerdict, frame: bytes | bytearray | None, sysid: int, compid: int) -> Refusal:
        """What to say about a refused frame (its stream and timestamps when it carries a signature)."""
        if frame is None or len(frame) < 13 or verdict in (SignatureVerdict.UNSIGNED, SignatureVerdict.BAD_SIGNATURE):
            return Refusal(verdict, None, None, None)
        stream = (frame[-13], int(sysid), int(compid))
        return Refusal(verdict, stream, int.from_bytes(bytes(frame[-12:-6]), "little"), self.streams.get(stream))

    def _count(self, v: SignatureVerdict) -> SignatureVerdict:
        self.counts[v] += 1
        return v

    def note_unsigned(self) -> SignatureVerdict:
        """An unsigned frame came in (refused: every frame must be signed)."""
        return self._count(SignatureVerdict.UNSIGNED)

    # ------------------------------------------------------------ the file
    def flush(self, now: float | None = None, force: bool = False) -> None:
        """Write the state file if the table changed, the clock moved for ``CLOCK_SAVE_S``, or ``force``."""
        if self.path is None:
            return
        now = time.monotonic() if now is None else now
        clock_due = self.timestamp != self._saved_ts and now - self._saved_at >= CLOCK_SAVE_S
        if not (self._dirty or clock_due or force):
            return
        self._save(now)

    def _save(self, now: float) -> None:
        assert self.path is not None
        doc = {"version": STATE_VERSION, "key_id": self.key_id, "timestamp": self.timestamp,
               "streams": [[*k, v] for k, v in self.streams.items()]}
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.{secrets.token_hex(4)}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                json.dump(doc, f)
            os.replace(tmp, self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise SigningStateError(f"cannot write the signing state {self.path}: {exc.strerror or exc}") from exc
        self._dirty = False
        self._saved_ts = self.timestamp
        self._saved_at = now

    def _load(self) -> None:
        assert self.path is not None
        private_dir(self.path.parent)
        if not self.path.exists():
            self._save(time.monotonic())  # the folder is writable: find out now, not at the first frame
            return
        check_private_file(self.path, "signing state")
        try:
            doc = json.loads(self.path.read_text())
            stored_ts = int(doc["timestamp"])
            streams = [(int(a), int(b), int(c), int(t)) for a, b, c, t in doc["streams"]]
            same_key = doc["key_id"] == self.key_id
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SigningStateError(f"signing state {self.path} is unreadable ({exc}); it keeps old frames "
                                    "from being replayed: repair it, or delete it knowingly") from exc
        self.timestamp = max(self.timestamp, stored_ts + RESTART_MARGIN)
        self.restored = True
        if same_key:
            for a, b, c, t in streams[-MAX_STREAMS:]:
                self.streams[(a, b, c)] = t
            self.restored_streams = len(self.streams)
        self._save(time.monotonic())
