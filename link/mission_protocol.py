"""The MAVLink mission protocol (mission type MISSION), with atomic uploads.

Upload: MISSION_COUNT -> the vehicle asks for each item with
MISSION_REQUEST_INT (MISSION_REQUEST once the client has shown it speaks only
the legacy MISSION_ITEM) -> MISSION_ACK. Each item is checked as it arrives
(command, frame, parameters, coordinates) and a bad one ends the upload with
the matching MAV_MISSION_RESULT. Out-of-sequence items are answered by asking
again for the expected one; duplicates are ignored; an unanswered request is
repeated every 250 ms (1500 ms for the first item), at most 5 times, then the
upload is cancelled (MAV_MISSION_OPERATION_CANCELLED). When the last item is
in, the whole mission is converted to local NED about home
(:class:`controller.transport.wire.MissionItem`) and offered to the controller
(:class:`controller.transport.wire.MissionRequest`); only if it accepts is the stored
mission replaced, and its :class:`~controller.transport.wire.Reply` becomes the ack. So
the running mission is untouched by any failed, cancelled or refused upload.

Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT /
MISSION_REQUEST -> MISSION_ITEM_INT / MISSION_ITEM, exactly the items
uploaded. Clear: MISSION_CLEAR_ALL (or a count of 0). Set current:
MISSION_SET_CURRENT. Fence and rally: MAV_MISSION_UNSUPPORTED for every
operation. Partial writes: MAV_MISSION_UNSUPPORTED (uploads are whole).

Items: NAV_TAKEOFF, NAV_WAYPOINT (param1 hold time becomes a loiter),
NAV_SPLINE_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, DO_CHANGE_SPEED. Frames:
GLOBAL / GLOBAL_INT (altitude AMSL), GLOBAL_RELATIVE_ALT(_INT) (above home),
LOCAL_NED; DO_CHANGE_SPEED also MISSION. Latitude and longitude 0, 0 (or NaN
in the float message) in a global frame mean "here": the previous item's
horizontal position (for the first one, where the vehicle is).

Home at seq 0: QGC WPL files, and MAVProxy's ``wp load``, carry home as item
0, a NAV_WAYPOINT in the absolute GLOBAL frame. Decision: an item 0 that is a
NAV_WAYPOINT in MAV_FRAME_GLOBAL or MAV_FRAME_GLOBAL_INT is the home entry: it
is stored and downloaded like any item but not flown, and it does not move
home (home is the simulation origin, ``--home``). Tools that do not send home
(MAVSDK, QGroundControl for PX4) use relative-altitude frames, so their item
0 is flown.

Restarts: the accepted mission is also written to ``--mission-store`` (a
small JSON file). An adapter restarted while the controller holds a mission
adopts the stored one only when its id (a hash of the content) is the one
the controller's status reports, so a stale file is never served.

Progress: the controller's status reports the index of the item being flown
and the last one reached (indices into the items it was given); they are
mapped back to MAVLink sequence numbers for MISSION_CURRENT and
MISSION_ITEM_REACHED (one for every item passed, in order, none for home).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from controller.transport import wire
from controller.model.enums import Command, ItemKind, Mode, Result

if TYPE_CHECKING:
    from link.adapter import Adapter

M = mavlink
MISSION = M.MAV_MISSION_TYPE_MISSION
FIRST_ITEM_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
MAX_COUNT = wire.MAX_MISSION_ITEMS  # MAVLink items (incl. home); flyable items can only be fewer or equal
MAX_HOLD_S = 3600.0
MAX_SPEED = 30.0  # m/s, DO_CHANGE_SPEED upper bound

GLOBAL_ABS = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
GLOBAL_REL = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
GLOBAL = GLOBAL_ABS + GLOBAL_REL
LOCAL = (M.MAV_FRAME_LOCAL_NED,)
NAV_COMMANDS = {
    M.MAV_CMD_NAV_WAYPOINT: ItemKind.WAYPOINT,
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: ItemKind.SPLINE_WAYPOINT,
    M.MAV_CMD_NAV_LOITER_TIME: ItemKind.LOITER_TIME,
    M.MAV_CMD_NAV_LAND: ItemKind.LAND,
    M.MAV_CMD_NAV_TAKEOFF: ItemKind.TAKEOFF,
}
SUPPORTED = set(NAV_COMMANDS) | {M.MAV_CMD_DO_CHANGE_SPEED}

_REPLY = {
    Result.ACCEPTED: M.MAV_MISSION_ACCEPTED,
    Result.DENIED: M.MAV_MISSION_DENIED,
    Result.FAILED: M.MAV_MISSION_ERROR,
    Result.UNSUPPORTED: M.MAV_MISSION_UNSUPPORTED,
    Result.INVALID: M.MAV_MISSION_INVALID,
    Result.UNKNOWN: M.MAV_MISSION_ERROR,
    Result.NO_SPACE: M.MAV_MISSION_NO_SPACE,
}


def result_name(r: int) -> str:
    e = M.enums["MAV_MISSION_RESULT"].get(r)
    return e.name if e is not None else str(r)


@dataclass(frozen=True)
class Item:
    """One MAVLink mission item as received. Global frames: x, y in degE7 (int); else as sent."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float  # int degE7 (global, location command) or metres / raw value
    y: float
    z: float
    has_location: bool

    @classmethod
    def from_int(cls, m) -> "Item":
        loc = m.command in NAV_COMMANDS
        if loc and m.frame in LOCAL:
            x, y = m.x / 1e4, m.y / 1e4  # MISSION_ITEM_INT local frames: metres * 1e4
        else:
            x, y = m.x, m.y
        return cls(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2, m.param3,
                   m.param4, x, y, m.z, loc)

    @classmethod
    def from_float(cls, m) -> "Item":
        loc = m.command in NAV_COMMANDS
        x, y = m.x, m.y
        if loc and m.frame in GLOBAL:
            # Degrees -> degE7; NaN and inf stay as they are, for the checks (NaN may mean "here").
            x = round(x * 1e7) if math.isfinite(x) else x
            y = round(y * 1e7) if math.isfinite(y) else y
        return cls(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2, m.param3,
                   m.param4, x, y, m.z, loc)

    def global_xy(self) -> bool:
        return self.has_location and self.frame in GLOBAL

    def encode_int(self, mav, target_system: int, target_component: int):
        if self.global_xy():
            x = int(self.x) if math.isfinite(self.x) else 0
            y = int(self.y) if math.isfinite(self.y) else 0
        elif self.has_location:
            x, y = int(round(self.x * 1e4)), int(round(self.y * 1e4))
        else:
            x = int(self.x) if math.isfinite(self.x) else 0
            y = int(self.y) if math.isfinite(self.y) else 0
        x = max(-2**31, min(2**31 - 1, x))
        y = max(-2**31, min(2**31 - 1, y))
        return mav.mission_item_int_encode(target_system, target_component, self.seq, self.frame, self.command,
                                           self.current, self.autocontinue, self.param1, self.param2,
                                           self.param3, self.param4, x, y, self.z, MISSION)

    def encode_float(self, mav, target_system: int, target_component: int):
        x, y = (self.x / 1e7, self.y / 1e7) if self.global_xy() else (self.x, self.y)
        return mav.mission_item_encode(target_system, target_component, self.seq, self.frame, self.command,
                                       self.current, self.autocontinue, self.param1, self.param2, self.param3,
                                       self.param4, float(x), float(y), self.z, MISSION)


def is_home_entry(it: Item) -> bool:
    return it.seq == 0 and it.command == M.MAV_CMD_NAV_WAYPOINT and it.frame in GLOBAL_ABS


def check_item(it: Item) -> int:
    """MAV_MISSION_ACCEPTED or the result that refuses this item on its own."""
    if it.command not in SUPPORTED:
        return M.MAV_MISSION_UNSUPPORTED
    if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
        if it.frame not in GLOBAL + LOCAL + (M.MAV_FRAME_MISSION,):
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        if not math.isfinite(it.param1) or int(it.param1) not in (0, 1) or it.param1 != int(it.param1):
            return M.MAV_MISSION_INVALID_PARAM1  # airspeed / ground speed only (no wind: the same)
        if not math.isfinite(it.param2) or not (it.param2 in (-1.0, -2.0) or 0.0 < it.param2 <= MAX_SPEED):
            return M.MAV_MISSION_INVALID_PARAM2
        return M.MAV_MISSION_ACCEPTED
    if it.frame not in GLOBAL + LOCAL:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    hold = it.param1
    if it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_SPLINE_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME):
        if not math.isfinite(hold) or not 0.0 <= hold <= MAX_HOLD_S:
            return M.MAV_MISSION_INVALID_PARAM1
    if it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND):
        if not (math.isnan(it.param4) or -360.0 <= it.param4 <= 360.0):
            return M.MAV_MISSION_INVALID_PARAM4
    here_ok = it.command in (M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND)  # NaN position: "here"
    if it.frame in GLOBAL:
        if math.isnan(it.x) or math.isnan(it.y):
            if not (here_ok and math.isnan(it.x) and math.isnan(it.y)):
                return M.MAV_MISSION_INVALID_PARAM5_X if math.isnan(it.x) else M.MAV_MISSION_INVALID_PARAM6_Y
        else:
            if not math.isfinite(it.x) or abs(it.x) > 90e7:
                return M.MAV_MISSION_INVALID_PARAM5_X
            if not math.isfinite(it.y) or abs(it.y) > 180e7:
                return M.MAV_MISSION_INVALID_PARAM6_Y
    else:
        if not math.isfinite(it.x):
            return M.MAV_MISSION_INVALID_PARAM5_X
        if not math.isfinite(it.y):
            return M.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(it.z) and not (it.command == M.MAV_CMD_NAV_LAND and math.isnan(it.z)):
        return M.MAV_MISSION_INVALID_PARAM7
    return M.MAV_MISSION_ACCEPTED


@dataclass
class Conversion:
    result: int
    items: list[wire.MissionItem] = field(default_factory=list)
    cruise_speed: float = 0.0  # m/s, 0: the controller's AP_CRUISE
    text: str = ""


def to_wire(items: list[Item], adapter_cfg, start_ne: tuple[float, float]) -> Conversion:
    """Convert a whole checked mission to controller items in NED about home (or refuse it)."""
    home = adapter_cfg.home
    cruise = adapter_cfg.cruise_speed
    out: list[wire.MissionItem] = []
    prev_ne = start_ne
    for it in items:
        if is_home_entry(it):
            continue
        if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
            if it.param2 == -1.0 or (it.param2 == -2.0 and cruise <= 0.0):
                continue  # "no change" (or "back to default" with no default of ours to give)
            speed = cruise if it.param2 == -2.0 else float(it.param2)
            out.append(wire.MissionItem(ItemKind.CHANGE_SPEED, it.seq, (prev_ne[0], prev_ne[1], 0.0), speed))
            continue
        kind = NAV_COMMANDS[it.command]
        if it.frame in GLOBAL:
            here = (math.isnan(it.x) and math.isnan(it.y)) or (it.x == 0 and it.y == 0)
            z = 0.0 if math.isnan(it.z) else float(it.z)
            alt_home = z - home.alt if it.frame in GLOBAL_ABS else z
            if here:
                n, e = prev_ne
            else:
                n, e, _ = home.to_ned(it.x / 1e7, it.y / 1e7, home.alt)
            d = -alt_home
        else:
            n, e, d = float(it.x), float(it.y), float(it.z) if math.isfinite(it.z) else 0.0
        if kind == ItemKind.LAND:
            d = 0.0  # down to the ground, wherever the item's altitude says
        if abs(n) > adapter_cfg.max_range:
            return Conversion(M.MAV_MISSION_INVALID_PARAM5_X, text=f"item {it.seq} is {n / 1000:.1f} km north of home")
        if abs(e) > adapter_cfg.max_range:
            return Conversion(M.MAV_MISSION_INVALID_PARAM6_Y, text=f"item {it.seq} is {e / 1000:.1f} km east of home")
        if -d > adapter_cfg.max_alt:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {it.seq} is {-d:.0f} m above home")
        if kind != ItemKind.LAND and d > 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {it.seq} is below home")
        if kind == ItemKind.TAKEOFF and -d <= 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"takeoff item {it.seq} has no altitude")
        has_yaw = (it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND)
                   and math.isfinite(it.param4))
        yaw = math.radians(it.param4) if has_yaw else 0.0
        param = float(it.param1) if kind == ItemKind.LOITER_TIME else 0.0
        out.append(wire.MissionItem(kind, it.seq, (n, e, d), param, yaw, has_yaw))
        if kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT) and it.param1 > 0.0:
            out.append(wire.MissionItem(ItemKind.LOITER_TIME, it.seq, (n, e, d), float(it.param1)))
        prev_ne = (n, e)
    if len(out) > wire.MAX_MISSION_ITEMS:
        return Conversion(M.MAV_MISSION_NO_SPACE, text=f"{len(out)} items, at most {wire.MAX_MISSION_ITEMS}")
    return Conversion(M.MAV_MISSION_ACCEPTED, out, cruise)


@dataclass
class Upload:
    sysid: int
    compid: int
    count: int
    items: list[Item] = field(default_factory=list)
    legacy: bool = False  # the client sent MISSION_ITEM: ask with MISSION_REQUEST
    deadline: float = 0.0
    retries: int = 0
    waiting_controller: bool = False


@dataclass
class StoredMission:
    items: tuple[Item, ...] = ()
    wire_items: tuple[wire.MissionItem, ...] = ()
    mission_id: int = 0


log = logging.getLogger("link.mission")


def save_mission(path: Path, mission: StoredMission) -> None:
    """Write ``mission`` to ``path`` atomically (temp file + rename)."""
    data = {
        "mission_id": mission.mission_id,
        "items": [dataclasses.asdict(i) for i in mission.items],
        "wire_items": [{**dataclasses.asdict(w), "kind": int(w.kind)} for w in mission.wire_items],
    }
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def load_mission(path: Path) -> StoredMission | None:
    try:
        data = json.loads(path.read_text())
        items = tuple(Item(**d) for d in data["items"])
        wire_items = tuple(
            wire.MissionItem(ItemKind(d["kind"]), int(d["seq"]), tuple(d["pos_ned"]), float(d["param"]),
                             float(d["yaw"]), bool(d["has_yaw"]))
            for d in data["wire_items"]
        )
        return StoredMission(items, wire_items, int(data["mission_id"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.debug("no stored mission in %s: %s", path, exc)
        return None


class MissionProtocol:
    """Mission handlers and state of one adapter."""

    def __init__(self, adapter: "Adapter") -> None:
        self.a = adapter
        self.store = Path(adapter.cfg.mission_store) if adapter.cfg.mission_store else None
        self._store_tried: set[int] = set()  # mission ids looked up in the store already
        self.mission = StoredMission()
        self.upload: Upload | None = None
        self.reached_seq = -1  # last MISSION_ITEM_REACHED sent
        self.current_seq = 0
        self.results: dict[int, int] = {}  # MAV_MISSION_RESULT -> count (for tests and reports)

    # ---------------------------------------------------------- index <-> seq
    def seq_to_index(self, seq: int) -> int:
        """Index of the first controller item at or after MAVLink ``seq`` (0 when none)."""
        for i, w in enumerate(self.mission.wire_items):
            if w.seq >= seq:
                return i
        return 0 if not self.mission.wire_items else len(self.mission.wire_items) - 1

    def index_to_seq(self, index: int) -> int | None:
        if 0 <= index < len(self.mission.wire_items):
            return self.mission.wire_items[index].seq
        return None

    # ---------------------------------------------------------------- sending
    def _ack(self, sysid: int, compid: int, result: int, mission_type: int = MISSION) -> None:
        self.results[result] = self.results.get(result, 0) + 1
        self.a.send(self.a.mav.mission_ack_encode(sysid, compid, result, mission_type))

    def _request(self, up: Upload) -> None:
        seq = len(up.items)
        if up.legacy:
            self.a.send(self.a.mav.mission_request_encode(up.sysid, up.compid, seq, MISSION))
        else:
            self.a.send(self.a.mav.mission_request_int_encode(up.sysid, up.compid, seq, MISSION))
        up.deadline = time.monotonic() + (FIRST_ITEM_TIMEOUT_S if seq == 0 else ITEM_TIMEOUT_S)

    def _fail(self, up: Upload, result: int, text: str = "") -> None:
        if self.upload is up:
            self.upload = None
        self._ack(up.sysid, up.compid, result)
        msg = f"mission upload refused: {result_name(result)}" + (f" ({text})" if text else "")
        self.a.statustext(M.MAV_SEVERITY_WARNING, msg)

    def _not_mission(self, m) -> bool:
        """Fence / rally / other types: a clean UNSUPPORTED. True when handled here."""
        mt = getattr(m, "mission_type", MISSION)
        if mt == MISSION:
            return False
        self._ack(m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, mt)
        return True

    # ----------------------------------------------------------------- upload
    def handle_mission_count(self, m, addr) -> None:
        if self._not_mission(m):
            return
        src = (m.get_srcSystem(), m.get_srcComponent())
        up = self.upload
        if up is not None and ((up.sysid, up.compid) != src or up.waiting_controller):
            self._ack(*src, M.MAV_MISSION_DENIED)  # busy with another transfer
            return
        if m.count > MAX_COUNT:
            self.upload = None
            self._ack(*src, M.MAV_MISSION_NO_SPACE)
            self.a.statustext(M.MAV_SEVERITY_WARNING, f"mission of {m.count} items refused: at most {MAX_COUNT}")
            return
        if m.count == 0:
            self.upload = None
            self._replace(src, [], [])
            return
        self.upload = Upload(src[0], src[1], m.count)
        self._request(self.upload)

    def handle_mission_item_int(self, m, addr) -> None:
        if self._not_mission(m):
            return
        self._item(m, Item.from_int, legacy=False)

    def handle_mission_item(self, m, addr) -> None:
        """Legacy float item: accepted like the INT one; further requests use MISSION_REQUEST."""
        if self._not_mission(m):
            return
        self._item(m, Item.from_float, legacy=True)

    def _item(self, m, convert, legacy: bool) -> None:
        up = self.upload
        src = (m.get_srcSystem(), m.get_srcComponent())
        if up is None or (up.sysid, up.compid) != src:
            return  # stray (e.g. a late duplicate after the ack): nothing to answer
        if up.waiting_controller:
            return
        expected = len(up.items)
        if m.seq < expected:
            return  # a duplicate, answered before
        if m.seq != expected:
            self._request(up)  # out of sequence: ask again for the one we need
            return
        up.legacy = legacy
        it = convert(m)
        res = check_item(it)
        if res != M.MAV_MISSION_ACCEPTED:
            self._fail(up, res, f"item {it.seq} {_cmd(it.command)}")
            return
        up.items.append(it)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        start = self.a.view.pos_ned()
        conv = to_wire(up.items, self.a.cfg, (float(start[0]), float(start[1])))
        if conv.result != M.MAV_MISSION_ACCEPTED:
            self._fail(up, conv.result, conv.text)
            return
        up.waiting_controller = True
        self._replace(src, up.items, conv.items, conv.cruise_speed, up)

    def _replace(self, src, items: list[Item], wire_items: list[wire.MissionItem], cruise: float = 0.0,
                 up: Upload | None = None) -> None:
        """Offer the new mission to the controller; store it and ack only if it accepts."""
        if wire_items:
            body = wire.MissionRequest(0, tuple(wire_items), cruise).encode()
            # Content hash as the id; 31 bits because StatusMsg carries it as a signed int32.
            mission_id = (zlib.crc32(body) & 0x7FFFFFFF) or 1
        else:
            mission_id = 0
        req = wire.MissionRequest(mission_id, tuple(wire_items), cruise)

        def done(payload: bytes | None, err: str) -> None:
            if self.upload is up and up is not None:
                self.upload = None
            if payload is None:
                self._ack(*src, M.MAV_MISSION_ERROR)
                self.a.statustext(M.MAV_SEVERITY_ERROR, f"mission not stored: {err}")
                return
            try:
                rep = wire.Reply.decode(payload)
            except wire.WireError as exc:
                self._ack(*src, M.MAV_MISSION_ERROR)
                self.a.statustext(M.MAV_SEVERITY_ERROR, f"mission: bad reply ({exc})")
                return
            result = _REPLY[rep.result]
            if result == M.MAV_MISSION_ACCEPTED:
                self.mission = StoredMission(tuple(items), tuple(wire_items), mission_id)
                if self.store is not None:
                    try:
                        save_mission(self.store, self.mission)
                    except OSError as exc:
                        self.a.rlog("mission-store", logging.WARNING, "cannot write %s: %s", self.store, exc)
                self.reached_seq = -1
                self.current_seq = self.mission.wire_items[0].seq if self.mission.wire_items else 0
                self._ack(*src, result)  # (the controller's own event announces it)
                self.a.telemetry.send_now("MISSION_CURRENT")
            else:
                self._ack(*src, result)
                self.a.statustext(M.MAV_SEVERITY_WARNING, "mission refused by the controller: "
                                  + (rep.text or rep.result.name.lower()))

        if self.a.remote is None:
            done(None, "no controller link")
            return
        self.a.remote.request(req.encode(), done)

    def tick(self, now: float) -> None:
        """Repeat an unanswered item request; give up after the retries."""
        up = self.upload
        if up is None or up.waiting_controller or now < up.deadline:
            return
        if up.retries >= MAX_RETRIES:
            self.upload = None
            self._ack(up.sysid, up.compid, M.MAV_MISSION_OPERATION_CANCELLED)
            self.a.statustext(M.MAV_SEVERITY_WARNING,
                              f"mission upload timed out at item {len(up.items)} of {up.count}")
            return
        up.retries += 1
        self._request(up)

    def handle_mission_ack(self, m, addr) -> None:
        """The client cancels an upload with an error ack (acks after a download need nothing)."""
        up = self.upload
        if up is not None and (up.sysid, up.compid) == (m.get_srcSystem(), m.get_srcComponent()) \
                and not up.waiting_controller and getattr(m, "mission_type", MISSION) == MISSION:
            self.upload = None

    # --------------------------------------------------------------- download
    def handle_mission_request_list(self, m, addr) -> None:
        if self._not_mission(m):
            return
        self.a.send(self.a.mav.mission_count_encode(m.get_srcSystem(), m.get_srcComponent(),
                                                    len(self.mission.items), MISSION))

    def _download(self, m, as_int: bool) -> None:
        if self._not_mission(m):
            return
        src = (m.get_srcSystem(), m.get_srcComponent())
        if not 0 <= m.seq < len(self.mission.items):
            self._ack(*src, M.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = self.mission.items[m.seq]
        self.a.send(it.encode_int(self.a.mav, *src) if as_int else it.encode_float(self.a.mav, *src))

    def handle_mission_request_int(self, m, addr) -> None:
        self._download(m, True)

    def handle_mission_request(self, m, addr) -> None:
        self._download(m, False)

    # ------------------------------------------------------- clear / current
    def handle_mission_clear_all(self, m, addr) -> None:
        mt = getattr(m, "mission_type", MISSION)
        src = (m.get_srcSystem(), m.get_srcComponent())
        if mt not in (MISSION, M.MAV_MISSION_TYPE_ALL):
            self._ack(*src, M.MAV_MISSION_UNSUPPORTED, mt)
            return
        if self.upload is not None and (self.upload.sysid, self.upload.compid) != src:
            self._ack(*src, M.MAV_MISSION_DENIED, mt)
            return
        self.upload = None
        self._replace(src, [], [])

    def handle_mission_write_partial_list(self, m, addr) -> None:
        mt = getattr(m, "mission_type", MISSION)
        self._ack(m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, mt)
        self.a.statustext(M.MAV_SEVERITY_WARNING, "partial mission writes unsupported: upload the whole mission")

    def handle_mission_set_current(self, m, addr) -> None:
        if self.a.remote is None:
            return
        idx = self.seq_to_index(int(m.seq))

        def done(payload: bytes | None, err: str) -> None:
            rep = None
            if payload is not None:
                try:
                    rep = wire.Reply.decode(payload)
                except wire.WireError:
                    rep = None
            if rep is not None and rep.result == Result.ACCEPTED:
                self.current_seq = self.index_to_seq(idx) or int(m.seq)
                self.a.telemetry.send_now("MISSION_CURRENT")
            else:
                self.a.statustext(M.MAV_SEVERITY_WARNING, f"set current item {m.seq} refused: "
                                  + (rep.text if rep is not None and rep.text else err or "denied"))

        self.a.remote.request(
            wire.CommandRequest(Command.SET_MISSION_CURRENT, False, float(idx)).encode(), done)

    # -------------------------------------------------------------- progress
    def on_status(self, old: wire.StatusMsg | None, new: wire.StatusMsg) -> None:
        """Turn the controller's progress into MISSION_CURRENT / MISSION_ITEM_REACHED."""
        if new.mission_id != self.mission.mission_id:
            if not self._adopt(new):
                return  # not the mission we hold (a clear in flight, or one uploaded before a restart)
        cur = self.index_to_seq(new.mission_current)
        if cur is not None and cur != self.current_seq:
            self.current_seq = cur
            self.a.telemetry.send_now("MISSION_CURRENT")
        reached = self.index_to_seq(new.mission_reached)
        if reached is None:
            if new.mission_reached < 0:
                self.reached_seq = -1  # restarted
            return
        if reached < self.reached_seq:
            self.reached_seq = -1
        first = self.reached_seq + 1
        for seq in range(first, reached + 1):
            if seq < len(self.mission.items) and is_home_entry(self.mission.items[seq]):
                continue
            self.a.send(self.a.mav.mission_item_reached_encode(seq))
        self.reached_seq = max(self.reached_seq, reached)

    def controller_restarted(self) -> None:
        """A controller came back (it holds no mission): offer it the mission we hold, same id."""
        m = self.mission
        if not m.wire_items or self.a.remote is None:
            return
        req = wire.MissionRequest(m.mission_id, m.wire_items, self.a.cfg.cruise_speed)

        def done(payload: bytes | None, err: str) -> None:
            ok = False
            if payload is not None:
                try:
                    ok = wire.Reply.decode(payload).result == Result.ACCEPTED
                except wire.WireError:
                    ok = False
            if ok:
                self.a.statustext(M.MAV_SEVERITY_INFO, "mission handed to the restarted controller")
            else:
                self.a.statustext(M.MAV_SEVERITY_WARNING, "restarted controller did not take the mission: "
                                  + (err or "refused") + "; upload it again")

        self.a.remote.request(req.encode(), done)

    def _adopt(self, st: wire.StatusMsg) -> bool:
        """After a restart: take the stored mission if it is the one the controller flies."""
        if self.store is None or st.mission_id == 0 or st.mission_id in self._store_tried or self.upload:
            return False
        self._store_tried.add(st.mission_id)
        m = load_mission(self.store)
        if m is None or m.mission_id != st.mission_id:
            return False
        self.mission = m
        seq = self.index_to_seq(st.mission_reached)
        self.reached_seq = seq if seq is not None else -1  # no replay of what was reached before
        self.current_seq = self.index_to_seq(st.mission_current) or 0
        self.a.statustext(M.MAV_SEVERITY_INFO, f"mission of {len(m.items)} items restored")
        return True

    def current_for_telemetry(self) -> tuple[int, int, int]:
        """(seq, total, MISSION_STATE) for MISSION_CURRENT."""
        total = len(self.mission.items)
        if total == 0:
            return 0, 0, M.MISSION_STATE_NO_MISSION
        st = self.a.view.status
        items = self.mission.items
        last = items[-1].seq
        if self.reached_seq >= last:
            state = M.MISSION_STATE_COMPLETE
        elif st is not None and st.mission_id == self.mission.mission_id and st.mode == Mode.MISSION:
            state = M.MISSION_STATE_ACTIVE
        elif self.reached_seq >= 0:
            state = M.MISSION_STATE_PAUSED
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return self.current_seq, total, state


def _cmd(cmd: int) -> str:
    e = M.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else f"command {cmd}"
