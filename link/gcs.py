"""The ground station: the one pymavlink client that talks to the vehicle as a GCS does.

``vtol-sitl fly`` (:mod:`sitl.fly`) flies missions with it and the tests
drive the adapter with it, so both speak the protocols the same way:

- connecting: ``GroundStation("udpin:127.0.0.1:14550")`` listens where the
  adapter sends (its default); ``"udpout:HOST:PORT"`` sends to an adapter
  that listens, which learns of us from our heartbeats. Source system 255,
  component 190 (MAV_COMP_ID_MISSIONPLANNER), MAVLink 2;
- the mission protocol, for any ``mission_type`` (mission, fence, rally
  points): upload (MISSION_COUNT, then each MISSION_REQUEST_INT /
  MISSION_REQUEST answered with its item; an optional ``on_request`` hook
  answers instead, so fault tests can drop, duplicate or reorder items),
  download, clear, set current; 1.5 s per answer and 5 retries, the
  protocol's defaults; :meth:`GroundStation.upload_plan` uploads a mission
  file's fence, rally points and mission, in that order (so the vehicle
  judges the mission against the fence it will fly in);
- COMMAND_LONG and COMMAND_INT until their COMMAND_ACK (2 s, 3 tries with a
  rising ``confirmation``; MAV_RESULT_IN_PROGRESS waits for the final ack),
  and helpers for arm, disarm, takeoff, land, mission start and PX4 modes;
- the parameter protocol: list (missing indices asked again), get, set;
- messages: :meth:`GroundStation.recv`, :meth:`~GroundStation.wait` with a
  predicate, :meth:`~GroundStation.collect`, :meth:`~GroundStation.drain`.
  Everything heard from the vehicle goes through the bookkeeping of
  :class:`Observed` (armed, landed state, items reached, STATUSTEXTs, their
  MAVLink 2 chunks joined); :meth:`~GroundStation.wait_text` waits for one;
- an optional ``.tlog`` of both directions (what ``mavlogdump.py`` reads).

A request that gets no answer returns None (a refusal returns the vehicle's
answer, to be judged by the caller); with ``check=True`` both raise
:class:`GroundStationError` with one line saying what happened.
"""

from __future__ import annotations

import collections
import math
import os
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from link.mission.item import MISSION, Item

FENCE, RALLY = 1, 2  # MAV_MISSION_TYPE_FENCE, MAV_MISSION_TYPE_RALLY
#: What each mission type is called in errors.
MISSION_TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally points"}

__all__ = [
    "GroundStation", "GroundStationError", "Observed", "GCS_SYSID", "GCS_COMPID",
    "MISSION_TIMEOUT_S", "MISSION_RETRIES", "COMMAND_TIMEOUT_S", "COMMAND_TRIES",
    "PARAM_TIMEOUT_S", "PARAM_RETRIES", "FORCE_MAGIC", "FENCE", "RALLY", "MISSION_TYPE_NAMES",
]

GCS_SYSID = 255
GCS_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER
MISSION_TIMEOUT_S = 1.5  # MAVLink mission protocol default
MISSION_RETRIES = 5
COMMAND_TIMEOUT_S = 2.0
COMMAND_TRIES = 3
IN_PROGRESS_TIMEOUT_S = 10.0  # after MAV_RESULT_IN_PROGRESS, for the final ack
PARAM_TIMEOUT_S = 3.0
PARAM_RETRIES = 3
FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: arm or disarm whatever the vehicle thinks
STATUSTEXTS_KEPT = 1000


class GroundStationError(RuntimeError):
    """The vehicle did not answer, or refused: ``str()`` is one line for the user.

    Raised by the methods given ``check=True``; it names the request and the
    vehicle's answer (its MAV_RESULT or MAV_MISSION_RESULT and its last STATUSTEXT).

    Examples
    --------
    >>> try:
    ...     gcs.takeoff(5.0, check=True)
    ... except GroundStationError as exc:
    ...     print(exc)
    takeoff: MAV_RESULT_TEMPORARILY_REJECTED (...)
    """


def _mavutil():
    os.environ["MAVLINK20"] = "1"  # before the dialect is (re)loaded
    from pymavlink import mavutil

    if mavutil.mavlink is None or not mavutil.mavlink20() or "v20" not in mavutil.mavlink.__name__:
        mavutil.set_dialect("all")
    return mavutil


@dataclass
class Observed:
    """What the ground station has heard from the vehicle, kept as messages come (``GroundStation.seen``).

    Attributes
    ----------
    heartbeat : MAVLink message or None
        The vehicle's last HEARTBEAT (its component's).
    armed, ever_armed : bool
        Armed now (from the HEARTBEAT), and at any time so far.
    landed_state : int or None
        EXTENDED_SYS_STATE's MAV_LANDED_STATE.
    ever_in_air : bool
        The landed state has said in air, taking off or landing.
    reached : set of int
        The MISSION_ITEM_REACHED sequence numbers heard.
    current : int or None
        MISSION_CURRENT's sequence number.
    statustext : collections.deque of str
        The last 1,000 STATUSTEXTs, whole (MAVLink 2 chunks joined).
    texts_heard : int
        STATUSTEXTs heard so far: a mark for ``GroundStation.wait_text``.
    time_boot_ms : int
        The vehicle's largest ``time_boot_ms`` heard.
    home_amsl : float or None
        HOME_POSITION's altitude, m AMSL.

    Examples
    --------
    >>> gcs.collect(5.0)
    >>> gcs.seen.armed, sorted(gcs.seen.reached), list(gcs.seen.statustext)[-1]
    """

    heartbeat: object | None = None
    armed: bool = False
    ever_armed: bool = False
    landed_state: int | None = None
    ever_in_air: bool = False
    reached: set[int] = field(default_factory=set)  # MISSION_ITEM_REACHED seqs
    current: int | None = None  # MISSION_CURRENT seq
    statustext: collections.deque = field(default_factory=lambda: collections.deque(maxlen=STATUSTEXTS_KEPT))
    texts_heard: int = 0  # STATUSTEXTs heard so far (whole texts, chunks joined): a mark for :meth:`GroundStation.wait_text`
    time_boot_ms: int = 0
    home_amsl: float | None = None  # m, HOME_POSITION's altitude


class GroundStation:
    """A pymavlink ground station for system ``target_system``: the protocols done as a ground station does them.

    Mission, fence and rally-point upload and download with the protocol's
    timeouts and retries, every command until its COMMAND_ACK, the parameter
    protocol, STATUSTEXT chunks joined, and what was heard kept in ``seen``.
    A request that gets no answer returns None and a refusal returns the
    vehicle's answer; with ``check=True`` both raise ``GroundStationError``.

    Parameters
    ----------
    url : str
        ``udpin:HOST:PORT`` (listen there, where the vehicle sends) or
        ``udpout:HOST:PORT`` (send there, where the vehicle listens; it learns
        of us from our first datagram).
    source_system, source_component : int
        Who we are (default 255/190, as Mission Planner and QGroundControl).
    target_system, target_component : int
        The vehicle (default 1/1, the adapter's).
    tlog : path, optional
        Record every message sent and received, as a ``.tlog`` (what ``mavlogdump.py`` reads).

    Raises
    ------
    ValueError
        A ``url`` that is neither ``udpin:`` nor ``udpout:``.

    Examples
    --------
    Against ``vtol-sitl up``:

    >>> from link.gcs import GroundStation
    >>> with GroundStation("udpout:127.0.0.1:14580", tlog="gcs.tlog") as gcs:
    ...     gcs.wait_ready()
    ...     gcs.upload_plan(read_mission("missions/paper-spiral.plan"))
    ...     gcs.arm(check=True)
    ...     gcs.start_mission(check=True)
    ...     gcs.wait("MISSION_ITEM_REACHED", timeout=60)
    """

    def __init__(self, url: str, *, source_system: int = GCS_SYSID, source_component: int = GCS_COMPID,
                 target_system: int = 1, target_component: int = 1, tlog: str | os.PathLike | None = None) -> None:
        kind = url.partition(":")[0]
        if kind not in ("udpin", "udpout"):
            raise ValueError(f"ground station {url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
        self.mavutil = _mavutil()
        self.mavlink = self.mavutil.mavlink
        self.conn = self.mavutil.mavlink_connection(url, source_system=source_system,
                                                    source_component=source_component, dialect="all")
        self.listening = kind == "udpin"
        self.source_system = source_system
        self.source_component = source_component
        self.target_system = target_system
        self.target_component = target_component
        self.seen = Observed()
        self._chunks: dict[int, list[str]] = {}  # STATUSTEXT id -> the chunks heard so far
        self._tlog = open(Path(tlog), "wb") if tlog is not None else None
        if self._tlog is not None:
            # .tlog: each message as sent or received, after a big-endian 64-bit time in microseconds.
            self.conn.message_hooks.append(lambda conn, msg: self._log(msg))  # received
            self.conn.mav.set_send_callback(self._log)  # sent

    @property
    def mav(self):
        """pymavlink's encoder and sender, for any message as it is.

        Examples
        --------
        >>> gcs.mav.ping_send(0, 0, 0, 0)
        """
        return self.conn.mav

    def _log(self, msg) -> None:
        if self._tlog is not None and msg.get_type() != "BAD_DATA":
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())

    def close(self) -> None:
        """Close the tlog and the connection (the ``with`` block does it)."""
        try:
            if self._tlog is not None:
                self._tlog.close()
                self._tlog = None
        finally:
            self.conn.close()

    def __enter__(self) -> "GroundStation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ receiving
    def recv(self, timeout: float):
        """The next message from the vehicle within ``timeout`` s (0: no wait), or None; ``seen`` updated.

        Examples
        --------
        >>> msg = gcs.recv(1.0)
        >>> msg.get_type() if msg else None
        'HEARTBEAT'
        """
        msg = self.conn.recv_match(blocking=timeout > 0, timeout=max(timeout, 0.0))
        return self._note(msg)

    def _note(self, msg):
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if msg.get_type().startswith("UNKNOWN_"):  # a message the dialect lacks: its sender is in the frame
            data = bytes(getattr(msg, "data", b""))
            return msg if len(data) > 5 and data[0] == 0xFD and data[5] == self.target_system else None
        if msg.get_srcSystem() != self.target_system:
            return None
        m, seen = self.mavlink, self.seen
        t = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            seen.time_boot_ms = max(seen.time_boot_ms, int(msg.time_boot_ms))
        if t == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
            seen.heartbeat = msg
            seen.armed = bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED)
            seen.ever_armed |= seen.armed
        elif t == "EXTENDED_SYS_STATE":
            seen.landed_state = msg.landed_state
            if msg.landed_state in (m.MAV_LANDED_STATE_IN_AIR, m.MAV_LANDED_STATE_TAKEOFF,
                                    m.MAV_LANDED_STATE_LANDING):
                seen.ever_in_air = True
        elif t == "MISSION_ITEM_REACHED":
            seen.reached.add(int(msg.seq))
        elif t == "MISSION_CURRENT":
            seen.current = int(msg.seq)
        elif t == "STATUSTEXT":
            self._statustext(msg)
        elif t == "HOME_POSITION":
            seen.home_amsl = msg.altitude / 1000.0
        return msg

    def _statustext(self, msg) -> None:
        """Note a STATUSTEXT; MAVLink 2 chunks (same ``id``) are joined, up to the first chunk under 50 bytes."""
        text = msg.text
        if getattr(msg, "id", 0):
            parts = self._chunks.setdefault(msg.id, [])
            parts.append(text)
            if len(text.encode("utf-8", "replace")) >= 50 and len(parts) < 32:
                return  # more to come
            del self._chunks[msg.id]
            text = "".join(parts)
            while len(self._chunks) > 8:  # chunks whose end never came
                self._chunks.pop(next(iter(self._chunks)))
        self.seen.statustext.append(text)
        self.seen.texts_heard += 1

    def wait(self, types: str | Iterable[str], timeout: float = 3.0, accept: Callable | None = None):
        """The first message of ``types`` (a name or names) for which ``accept(msg)`` holds, within ``timeout`` s; or None.

        Examples
        --------
        >>> gcs.wait("GLOBAL_POSITION_INT", 3.0, lambda m: m.relative_alt > 4500)  # above 4.5 m
        """
        types = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.recv(min(left, 0.1))
            if msg is not None and msg.get_type() in types and (accept is None or accept(msg)):
                return msg

    def wait_text(self, contains: str, timeout: float = 3.0, *, since: int | None = None) -> str | None:
        """The first whole STATUSTEXT (chunks joined) holding ``contains`` heard after mark ``since``, within ``timeout`` s.

        ``since`` is a ``seen.texts_heard`` taken before (default: now); None
        when no such text came in time.

        Examples
        --------
        >>> mark = gcs.seen.texts_heard
        >>> gcs.upload(items)
        >>> why = gcs.wait_text("mission", timeout=3, since=mark)  # the vehicle's reason when it refused
        """
        mark = self.seen.texts_heard if since is None else since
        deadline = time.monotonic() + timeout
        while True:
            new = self.seen.texts_heard - mark
            if new > 0:
                for text in list(self.seen.statustext)[-min(new, len(self.seen.statustext)):]:
                    if contains in text:
                        return text
                mark = self.seen.texts_heard
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.recv(min(left, 0.1))

    def collect(self, seconds: float, types: str | Iterable[str] | None = None) -> list:
        """Every message (of ``types``, if given) heard in the next ``seconds`` s.

        Examples
        --------
        >>> rate = len(gcs.collect(5.0, "ATTITUDE")) / 5.0  # per second
        """
        types = {types} if isinstance(types, str) else None if types is None else set(types)
        out = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            msg = self.recv(min(left, 0.1))
            if msg is not None and (types is None or msg.get_type() in types):
                out.append(msg)
        return out

    def drain(self) -> list:
        """Read (and note in ``seen``) everything already received, without waiting; the vehicle's messages among it.

        Examples
        --------
        >>> gcs.drain()
        """
        out = []
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            if self._note(msg) is not None:
                out.append(msg)
        return out

    def setup_signing(self, key: bytes, sign_outgoing: bool = True) -> None:
        """MAVLink 2 signing with the 32-byte ``key``: check what comes, sign what goes.

        Examples
        --------
        >>> import hashlib
        >>> gcs.setup_signing(hashlib.sha256(b"passphrase").digest())  # MAVProxy's passphrase rule
        """
        self.conn.setup_signing(key, sign_outgoing=sign_outgoing)

    def heartbeat(self) -> None:
        """Send our HEARTBEAT as a GCS: how a vehicle that listens (``udpout:`` here) learns of us.

        Its data-link failsafe counts these too (``COM_DL_LOSS_T``).

        Examples
        --------
        >>> gcs.heartbeat()
        """
        m = self.mavlink
        self.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)

    def wait_heartbeat(self, timeout: float = 30.0, *, ready: bool = False, check: Callable[[], None] | None = None):
        """The vehicle's HEARTBEAT; with ``ready``, one saying STANDBY or ACTIVE (it hears simulator and controller).

        ``check()`` is called every half second while waiting (it may raise,
        e.g. when the vehicle's process died). Raises ``GroundStationError``
        after ``timeout`` s.

        Examples
        --------
        >>> hb = gcs.wait_heartbeat(30, ready=True)
        >>> hb.autopilot == gcs.mavlink.MAV_AUTOPILOT_PX4
        True
        """
        m = self.mavlink
        states = (m.MAV_STATE_STANDBY, m.MAV_STATE_ACTIVE) if ready else None
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            if check is not None:
                check()
            if not self.listening:
                self.heartbeat()
            hb = self.wait("HEARTBEAT", min(left, 0.5), lambda h: h.get_srcComponent() == self.target_component
                           and (states is None or h.system_status in states))
            if hb is not None:
                return hb
        raise GroundStationError(f"no HEARTBEAT{' (standby)' if ready else ''} from system {self.target_system} "
                                 f"within {timeout:g} s")

    def wait_ready(self, timeout: float = 60.0, *, check: Callable[[], None] | None = None) -> None:
        """Wait until the vehicle is ready to fly: a STANDBY (or ACTIVE) HEARTBEAT, then a position.

        Raises ``GroundStationError`` after ``timeout`` s.

        Examples
        --------
        >>> gcs.wait_ready(60)
        """
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            self.wait_heartbeat(left, ready=True, check=check)
            if self.wait("GLOBAL_POSITION_INT", 2.0) is not None:
                return
        raise GroundStationError(f"system {self.target_system} not ready (STANDBY with a position) "
                                 f"within {timeout:g} s")

    # ------------------------------------------------------------ requests
    def _request(self, make: Callable[[int], object], types: str | Iterable[str], accept: Callable | None,
                 timeout: float, tries: int):
        """Send ``make(attempt)`` until an answer of ``types`` passes ``accept``; None after ``tries`` sends."""
        for attempt in range(max(tries, 1)):
            self.mav.send(make(attempt))
            msg = self.wait(types, timeout, accept)
            if msg is not None:
                return msg
        return None

    def _for_us(self, msg) -> bool:
        return getattr(msg, "target_system", self.source_system) in (0, self.source_system)

    def _result_name(self, enum: str, value: int) -> str:
        e = self.mavlink.enums[enum].get(value)
        return e.name if e is not None else str(value)

    # ------------------------------------------------------------ missions
    def _item_message(self, entry, seq: int, legacy: bool, mission_type: int):
        if isinstance(entry, Item):
            make = entry.to_float if legacy else entry.to_int
            return make(seq, self.target_system, self.target_component, mission_type)
        return entry  # a message, sent as it is

    def upload(self, items: Sequence, *, mission_type: int = MISSION,
               on_request: Callable[[object, int], list] | None = None, timeout: float = MISSION_TIMEOUT_S,
               retries: int = MISSION_RETRIES, check: bool = False):
        """Upload ``items`` as sequence 0..N-1; the final MISSION_ACK, or None when the vehicle stopped answering.

        Each entry is a ``link.mission.item.Item`` (sent as
        MISSION_ITEM_INT, or MISSION_ITEM when the vehicle asks with
        MISSION_REQUEST) or a message, sent as it is. ``on_request(request,
        times_asked)`` returns the messages to answer a request (the
        MISSION_REQUEST_INT or MISSION_REQUEST) with instead.
        Unanswered for ``timeout`` s, the last thing sent is sent again (the
        count, or the last items: the vehicle may be waiting for its
        controller after the last one), at most ``retries`` times in a row.
        ``mission_type`` is MISSION (0), ``FENCE`` or ``RALLY``.

        Examples
        --------
        >>> mission = read_mission("missions/spiral-short.waypoints")
        >>> ack = gcs.upload(mission.items, check=True)
        >>> ack.type == gcs.mavlink.MAV_MISSION_ACCEPTED
        True
        """
        m = self.mavlink
        items = list(items)
        self.drain()
        count = m.MAVLink_mission_count_message(self.target_system, self.target_component, len(items), mission_type)
        asked: collections.Counter = collections.Counter()
        last = [count]
        self.mav.send(count)
        silent = 0
        while True:
            msg = self.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), timeout,
                            lambda x: getattr(x, "mission_type", MISSION) == mission_type and self._for_us(x))
            if msg is None:
                silent += 1
                if silent > retries:
                    if check:
                        raise GroundStationError(f"mission upload: no answer from the vehicle after {retries} retries")
                    return None
                for f in last or [count]:
                    self.mav.send(f)
                continue
            silent = 0
            if msg.get_type() == "MISSION_ACK":
                if check and msg.type != m.MAV_MISSION_ACCEPTED:
                    name = MISSION_TYPE_NAMES.get(mission_type, "upload")
                    raise GroundStationError(f"the vehicle refused the {name}: "
                                             + self._result_name("MAV_MISSION_RESULT", msg.type) + self._why(name, 1.0))
                return msg
            seq = int(msg.seq)
            if not 0 <= seq < len(items):
                continue
            asked[seq] += 1
            legacy = msg.get_type() == "MISSION_REQUEST"
            last = (list(on_request(msg, asked[seq])) if on_request is not None
                    else [self._item_message(items[seq], seq, legacy, mission_type)])
            for f in last:
                self.mav.send(f)

    def _why(self, name: str, timeout: float) -> str:
        """`` (the vehicle's STATUSTEXT)`` that follows the refusal of an upload of ``name``, if one comes in time."""
        txt = self.wait_text(f"{name} ", timeout)
        return f" ({txt})" if txt is not None else ""

    def upload_plan(self, mission, *, check: bool = True) -> list:
        """Upload a ``link.mission.files.Mission``'s fence and rally points (when it has them), then its items.

        In that order, so the vehicle judges the mission against the fence it
        will fly in. Returns the MISSION_ACKs in that order; with ``check`` the
        first refusal raises ``GroundStationError`` naming the type.

        Examples
        --------
        >>> acks = gcs.upload_plan(read_mission("missions/qgc-survey.plan"))
        """
        acks = []
        for mission_type, items in ((FENCE, mission.fence), (RALLY, mission.rally), (MISSION, mission.items)):
            if items or mission_type == MISSION:
                acks.append(self.upload(items, mission_type=mission_type, check=check))
        return acks

    def download(self, *, mission_type: int = MISSION, as_int: bool = True, timeout: float = MISSION_TIMEOUT_S,
                 retries: int = MISSION_RETRIES) -> list:
        """The vehicle's items, in order, as MISSION_ITEM_INT (or legacy MISSION_ITEM) messages.

        Raises ``GroundStationError`` when the vehicle does not answer or refuses.

        Examples
        --------
        >>> items = gcs.download()
        >>> [it.command for it in items][:2]
        [22, 178]
        """
        m, ts, tc = self.mavlink, self.target_system, self.target_component
        ours = lambda x: getattr(x, "mission_type", MISSION) == mission_type and self._for_us(x)  # noqa: E731
        self.drain()
        ask = m.MAVLink_mission_request_list_message(ts, tc, mission_type)
        cnt = self._request(lambda _: ask, ("MISSION_COUNT", "MISSION_ACK"), ours, timeout, retries + 1)
        self._check_download(cnt, "MISSION_COUNT")
        item_type = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
        request = m.MAVLink_mission_request_int_message if as_int else m.MAVLink_mission_request_message
        out = []
        for seq in range(cnt.count):
            ask = request(ts, tc, seq, mission_type)
            it = self._request(lambda _: ask, (item_type, "MISSION_ACK"),
                               lambda x: ours(x) and (x.get_type() == "MISSION_ACK" or x.seq == ask.seq),
                               timeout, retries + 1)
            self._check_download(it, f"item {seq}")
            out.append(it)
        self.mav.send(m.MAVLink_mission_ack_message(ts, tc, m.MAV_MISSION_ACCEPTED, mission_type))
        return out

    def _check_download(self, msg, what: str) -> None:
        if msg is None:
            raise GroundStationError(f"mission download: no {what} from the vehicle")
        if msg.get_type() == "MISSION_ACK":
            raise GroundStationError(f"mission download refused at {what}: "
                                     + self._result_name("MAV_MISSION_RESULT", msg.type))

    def clear(self, *, mission_type: int = MISSION, timeout: float = MISSION_TIMEOUT_S,
              retries: int = MISSION_RETRIES, check: bool = False):
        """MISSION_CLEAR_ALL of ``mission_type``; the MISSION_ACK, or None.

        Examples
        --------
        >>> gcs.clear(mission_type=FENCE, check=True)
        """
        m = self.mavlink
        self.drain()
        ask = m.MAVLink_mission_clear_all_message(self.target_system, self.target_component, mission_type)
        ack = self._request(lambda _: ask, "MISSION_ACK", lambda x: x.mission_type == mission_type and self._for_us(x),
                            timeout, retries + 1)
        if check and (ack is None or ack.type != m.MAV_MISSION_ACCEPTED):
            raise GroundStationError("mission clear: " + ("no answer" if ack is None else
                                                          self._result_name("MAV_MISSION_RESULT", ack.type)))
        return ack

    def set_current(self, seq: int, *, timeout: float = MISSION_TIMEOUT_S, retries: int = MISSION_RETRIES):
        """MISSION_SET_CURRENT; the vehicle's MISSION_CURRENT at ``seq``, or None (refused or no answer).

        Examples
        --------
        >>> gcs.set_current(5)
        """
        m = self.mavlink
        self.drain()
        ask = m.MAVLink_mission_set_current_message(self.target_system, self.target_component, seq)
        return self._request(lambda _: ask, "MISSION_CURRENT", lambda x: x.seq == seq, timeout, retries + 1)

    # ------------------------------------------------------------ commands
    def command_long(self, command: int, *params: float, target_component: int | None = None,
                     timeout: float = COMMAND_TIMEOUT_S, tries: int = COMMAND_TRIES, check: bool = False,
                     what: str = ""):
        """COMMAND_LONG (params 1-7, missing ones 0) until its COMMAND_ACK; the ack, or None.

        Sent at most ``tries`` times, ``timeout`` s apart, with ``confirmation``
        0, 1, ...; MAV_RESULT_IN_PROGRESS waits for the final ack. With
        ``check`` a refusal or no answer raises ``GroundStationError`` named
        ``what`` (default: the command's name).

        Examples
        --------
        >>> m = gcs.mavlink
        >>> gcs.command_long(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3, check=True)  # Hold
        """
        m = self.mavlink
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG has 7 parameters, not {len(params)}")
        p = list(params) + [0.0] * (7 - len(params))
        tc = self.target_component if target_component is None else target_component
        return self._command(command, lambda n: m.MAVLink_command_long_message(
            self.target_system, tc, command, n, *p), timeout, tries, check, what)

    def command_int(self, command: int, *params: float, frame: int | None = None, x: int = 0, y: int = 0,
                    z: float = 0.0, target_component: int | None = None, timeout: float = COMMAND_TIMEOUT_S,
                    tries: int = COMMAND_TRIES, check: bool = False, what: str = ""):
        """COMMAND_INT (params 1-4; x, y degE7 in global frames; z) until its COMMAND_ACK; the ack, or None.

        ``frame`` defaults to MAV_FRAME_GLOBAL_RELATIVE_ALT_INT; the vehicle
        reads z as AMSL in every global frame, as PX4 does. COMMAND_INT has no
        ``confirmation``: a retry is the same message again.

        Examples
        --------
        >>> m = gcs.mavlink
        >>> gcs.command_int(m.MAV_CMD_DO_REPOSITION, -1, 1, 0, float("nan"), x=473977420, y=85455940,
        ...                 z=gcs.home_amsl() + 10.0, frame=m.MAV_FRAME_GLOBAL_INT, check=True)  # go 10 m above home
        """
        m = self.mavlink
        if len(params) > 4:
            raise ValueError(f"COMMAND_INT has 4 parameters before x, y, z, not {len(params)}")
        p = list(params) + [0.0] * (4 - len(params))
        fr = m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if frame is None else frame
        tc = self.target_component if target_component is None else target_component
        return self._command(command, lambda n: m.MAVLink_command_int_message(
            self.target_system, tc, fr, command, 0, 0, *p, x, y, z), timeout, tries, check, what)

    def _command(self, command: int, make: Callable[[int], object], timeout: float, tries: int, check: bool,
                 what: str):
        m = self.mavlink
        self.drain()
        ours = lambda a: a.command == command and self._for_us(a)  # noqa: E731
        ack = self._request(make, "COMMAND_ACK", ours, timeout, tries)
        if ack is not None and ack.result == m.MAV_RESULT_IN_PROGRESS:
            ack = self.wait("COMMAND_ACK", IN_PROGRESS_TIMEOUT_S,
                            lambda a: ours(a) and a.result != m.MAV_RESULT_IN_PROGRESS)
        if check:
            name = what or self._result_name("MAV_CMD", command)
            if ack is None:
                raise GroundStationError(f"{name}: no COMMAND_ACK after {tries} tries")
            if ack.result != m.MAV_RESULT_ACCEPTED:
                last = f" ({self.seen.statustext[-1]})" if self.seen.statustext else ""
                raise GroundStationError(f"{name}: {self._result_name('MAV_RESULT', ack.result)}{last}")
        return ack

    def arm(self, force: bool = False, **kw):
        """COMPONENT_ARM_DISARM 1 (``force``: param2 21196); the ack, as ``command_long``.

        Examples
        --------
        >>> gcs.arm(check=True)
        """
        kw.setdefault("what", "arm")
        return self.command_long(self.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, FORCE_MAGIC if force else 0.0, **kw)

    def disarm(self, force: bool = False, **kw):
        """COMPONENT_ARM_DISARM 0 (``force``: param2 21196, in the air too); the ack, as ``command_long``.

        Examples
        --------
        >>> gcs.disarm(check=True)
        """
        kw.setdefault("what", "disarm")
        return self.command_long(self.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_MAGIC if force else 0.0, **kw)

    def home_amsl(self, timeout: float = 3.0) -> float:
        """Home's altitude AMSL (m), from HOME_POSITION (asked for when not heard yet).

        Examples
        --------
        >>> gcs.home_amsl()
        488.0
        """
        if self.seen.home_amsl is None:
            self.command_long(self.mavlink.MAV_CMD_GET_HOME_POSITION, timeout=timeout / 3)
            self.wait("HOME_POSITION", timeout)
        if self.seen.home_amsl is None:
            raise GroundStationError(f"no HOME_POSITION from system {self.target_system}")
        return self.seen.home_amsl

    def takeoff(self, altitude: float = math.nan, **kw):
        """NAV_TAKEOFF to ``altitude`` m above home (NaN: the vehicle's ``MIS_TAKEOFF_ALT``).

        Sent as PX4 reads it: param7 AMSL, home's altitude (HOME_POSITION) added.

        Examples
        --------
        >>> gcs.arm(check=True)
        >>> gcs.takeoff(5.0, check=True)
        """
        kw.setdefault("what", "takeoff")
        nan = math.nan
        z = altitude if math.isnan(altitude) else self.home_amsl() + altitude
        return self.command_long(self.mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, nan, nan, nan, z, **kw)

    def protocol_version(self, timeout: float = 2.0):
        """REQUEST_MESSAGE PROTOCOL_VERSION (QGroundControl's first question); the message, or None.

        Examples
        --------
        >>> gcs.protocol_version().version
        200
        """
        from link.dialect import MAVLINK_MSG_ID_PROTOCOL_VERSION, decode_protocol_version

        ack = self.command_long(self.mavlink.MAV_CMD_REQUEST_MESSAGE, float(MAVLINK_MSG_ID_PROTOCOL_VERSION),
                                timeout=timeout)
        if ack is None or ack.result != self.mavlink.MAV_RESULT_ACCEPTED:
            return None
        frame = self.wait(f"UNKNOWN_{MAVLINK_MSG_ID_PROTOCOL_VERSION}", timeout)
        return None if frame is None else decode_protocol_version(frame.data)

    def return_to_launch(self, **kw):
        """NAV_RETURN_TO_LAUNCH (AUTO.RTL); the ack, as ``command_long``.

        Examples
        --------
        >>> gcs.return_to_launch(check=True)
        """
        kw.setdefault("what", "return to launch")
        return self.command_long(self.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, **kw)

    def set_mode_message(self, main: int, sub: int = 0) -> None:
        """The SET_MODE message to PX4's custom mode (``main``, ``sub``), QGroundControl's way: no answer but the HEARTBEAT's mode.

        Examples
        --------
        >>> gcs.set_mode_message(4, 5)  # AUTO.RTL
        >>> gcs.wait("HEARTBEAT", 3.0, lambda h: h.custom_mode == (4 << 16 | 5 << 24))
        """
        m = self.mavlink
        custom = (main & 0xFF) << 16 | (sub & 0xFF) << 24
        self.mav.send(m.MAVLink_set_mode_message(self.target_system, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom))

    def land(self, **kw):
        """NAV_LAND where the vehicle is; the ack, as ``command_long``.

        Examples
        --------
        >>> gcs.land(check=True)
        """
        kw.setdefault("what", "land")
        return self.command_long(self.mavlink.MAV_CMD_NAV_LAND, **kw)

    def start_mission(self, first: int = 0, last: int = 0, **kw):
        """MISSION_START from item ``first`` (0: the first); arms as PX4 does; the ack, as ``command_long``.

        Examples
        --------
        >>> gcs.start_mission(check=True)
        """
        kw.setdefault("what", "mission start")
        return self.command_long(self.mavlink.MAV_CMD_MISSION_START, float(first), float(last), **kw)

    def set_mode(self, main: int, sub: int = 0, **kw):
        """DO_SET_MODE to the PX4 custom mode (``main``, ``sub``), e.g. (4, 4) AUTO.MISSION (the table is ``link.modes``).

        Examples
        --------
        >>> gcs.set_mode(4, 3, check=True)  # AUTO.LOITER: hold
        """
        kw.setdefault("what", "set mode")
        base = self.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        return self.command_long(self.mavlink.MAV_CMD_DO_SET_MODE, float(base), float(main), float(sub), **kw)

    # ------------------------------------------------------------ parameters
    def param_get(self, name: str | int, *, timeout: float = PARAM_TIMEOUT_S, retries: int = PARAM_RETRIES):
        """PARAM_REQUEST_READ by name (or by index); the PARAM_VALUE, or None (an unknown name gets no answer).

        Examples
        --------
        >>> gcs.param_get("MIS_TAKEOFF_ALT").param_value
        2.5
        """
        m = self.mavlink
        if isinstance(name, int):
            ask = m.MAVLink_param_request_read_message(self.target_system, self.target_component, b"", name)
            accept = lambda v: v.param_index == name  # noqa: E731
        else:
            ask = m.MAVLink_param_request_read_message(self.target_system, self.target_component, name.encode(), -1)
            accept = lambda v: v.param_id == name  # noqa: E731
        self.drain()
        return self._request(lambda _: ask, "PARAM_VALUE", accept, timeout, retries + 1)

    def param_set(self, name: str, value: float, *, timeout: float = PARAM_TIMEOUT_S, retries: int = PARAM_RETRIES):
        """PARAM_SET (REAL32); the PARAM_VALUE the vehicle answers (the old value when it refused), or None.

        Examples
        --------
        >>> gcs.param_set("MPC_XY_CRUISE", 3.0).param_value
        3.0
        >>> gcs.param_set("MPC_XY_CRUISE", 99.0).param_value   # out of range: refused, the old value back
        3.0
        """
        m = self.mavlink
        ask = m.MAVLink_param_set_message(self.target_system, self.target_component, name.encode(), value,
                                          m.MAV_PARAM_TYPE_REAL32)
        self.drain()
        return self._request(lambda _: ask, "PARAM_VALUE", lambda v: v.param_id == name, timeout, retries + 1)

    def param_list(self, *, timeout: float = PARAM_TIMEOUT_S, retries: int = PARAM_RETRIES) -> list:
        """Every parameter (PARAM_REQUEST_LIST), as PARAM_VALUE messages by index; missing ones asked again by index.

        Examples
        --------
        >>> {p.param_id: p.param_value for p in gcs.param_list()}["NAV_ACC_RAD"]
        2.0
        """
        m, ts, tc = self.mavlink, self.target_system, self.target_component
        self.drain()
        got: dict[int, object] = {}
        count = None
        self.mav.send(m.MAVLink_param_request_list_message(ts, tc))
        for _ in range(retries + 1):
            while count is None or len(got) < count:
                v = self.wait("PARAM_VALUE", timeout)
                if v is None:
                    break
                count = v.param_count
                if 0 <= v.param_index < count:
                    got[v.param_index] = v
            if count is not None and len(got) >= count:
                break
            if count is None:  # nothing came: ask for the list again
                self.mav.send(m.MAVLink_param_request_list_message(ts, tc))
                continue
            for i in range(count):
                if i not in got:
                    self.mav.send(m.MAVLink_param_request_read_message(ts, tc, b"", i))
        return [got[i] for i in sorted(got)]
