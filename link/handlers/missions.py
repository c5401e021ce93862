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

Items: what the vehicle's capability table says it flies
(:data:`controller.autopilot.mission.capability.CAPABILITY`, in MAVLink
numbers by :mod:`link.mission.mapping`): NAV_TAKEOFF, NAV_WAYPOINT (param1
hold time becomes a loiter), NAV_SPLINE_WAYPOINT, NAV_LOITER_TIME, NAV_LAND,
DO_CHANGE_SPEED. Frames: GLOBAL / GLOBAL_INT (altitude AMSL),
GLOBAL_RELATIVE_ALT(_INT) (above home), LOCAL_NED; DO_CHANGE_SPEED also
MISSION. Each item is checked on its own by :func:`link.mission.checks.check_item`,
the whole mission (range, ceiling) by :func:`link.mission.convert.to_wire`.
Latitude and longitude 0, 0 (or NaN in the float message) in a global frame
mean "here": the previous item's horizontal position (for the first one,
where the vehicle is). Items are kept as :class:`link.mission.item.Item`,
so a download is bit-identical to the upload (MISSION_ITEM_INT or MISSION_ITEM).

Home at seq 0: QGC WPL files, and MAVProxy's ``wp load``, carry home as item
0, a NAV_WAYPOINT in the absolute GLOBAL frame. Decision: an item 0 that is a
NAV_WAYPOINT in MAV_FRAME_GLOBAL or MAV_FRAME_GLOBAL_INT is the home entry: it
is stored and downloaded like any item but not flown, and it does not move
home (home is the simulation origin, ``--home``). Tools that do not send home
(MAVSDK, QGroundControl for PX4) use relative-altitude frames, so their item
0 is flown.

Restarts: the accepted mission is also written to ``--mission-store`` (a
small JSON file, :mod:`link.mission.store`). An adapter restarted while the controller holds a mission
adopts the stored one only when its id (a hash of the content) is the one
the controller's status reports, so a stale file is never served.

Progress: the controller's status reports the index of the item being flown
and the last one reached (indices into the items it was given); they are
mapped back to MAVLink sequence numbers for MISSION_CURRENT and
MISSION_ITEM_REACHED (one for every item passed, in order, none for home).
"""

from __future__ import annotations

import logging
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from controller.autopilot.mission.capability import CAPABILITY
from controller.model.enums import Command, Mode, Result
from controller.transport import wire
from link.context import Address, LinkContext
from link.mission.checks import check_item, result_name
from link.mission.convert import is_home_entry, to_wire
from link.mission.item import Item
from link.mission.store import StoredMission, load_mission, save_mission

__all__ = ["MissionProtocol", "MAX_COUNT", "FIRST_ITEM_TIMEOUT_S", "ITEM_TIMEOUT_S", "MAX_RETRIES"]

M = mavlink
MISSION = M.MAV_MISSION_TYPE_MISSION
FIRST_ITEM_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
MAX_COUNT = CAPABILITY.limits.max_items  # MAVLink items (incl. home); flyable items can only be fewer or equal

_REPLY = {
    Result.ACCEPTED: M.MAV_MISSION_ACCEPTED,
    Result.DENIED: M.MAV_MISSION_DENIED,
    Result.FAILED: M.MAV_MISSION_ERROR,
    Result.UNSUPPORTED: M.MAV_MISSION_UNSUPPORTED,
    Result.INVALID: M.MAV_MISSION_INVALID,
    Result.UNKNOWN: M.MAV_MISSION_ERROR,
    Result.NO_SPACE: M.MAV_MISSION_NO_SPACE,
}


@dataclass
class Upload:
    """An upload in progress: who, how many, what came so far."""

    sysid: int
    compid: int
    count: int
    items: list[Item] = field(default_factory=list)
    legacy: bool = False  # the client sent MISSION_ITEM: ask with MISSION_REQUEST
    deadline: float = 0.0
    retries: int = 0
    waiting_controller: bool = False


class MissionProtocol:
    """The mission handlers, the mission held, and the progress reported (MISSION_CURRENT, MISSION_ITEM_REACHED)."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx
        self.store = Path(ctx.cfg.mission_store) if ctx.cfg.mission_store else None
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
        self.ctx.send(self.ctx.mav.mission_ack_encode(sysid, compid, result, mission_type))

    def _request(self, up: Upload) -> None:
        seq = len(up.items)
        if up.legacy:
            self.ctx.send(self.ctx.mav.mission_request_encode(up.sysid, up.compid, seq, MISSION))
        else:
            self.ctx.send(self.ctx.mav.mission_request_int_encode(up.sysid, up.compid, seq, MISSION))
        up.deadline = time.monotonic() + (FIRST_ITEM_TIMEOUT_S if seq == 0 else ITEM_TIMEOUT_S)

    def _fail(self, up: Upload, result: int, text: str = "") -> None:
        if self.upload is up:
            self.upload = None
        self._ack(up.sysid, up.compid, result)
        msg = f"mission upload refused: {result_name(result)}" + (f" ({text})" if text else "")
        self.ctx.statustext(M.MAV_SEVERITY_WARNING, msg)

    def _not_mission(self, m) -> bool:
        """Fence / rally / other types: a clean UNSUPPORTED. True when handled here."""
        mt = getattr(m, "mission_type", MISSION)
        if mt == MISSION:
            return False
        self._ack(m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, mt)
        return True

    # ----------------------------------------------------------------- upload
    def handle_mission_count(self, m, addr: Address) -> None:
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
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"mission of {m.count} items refused: at most {MAX_COUNT}")
            return
        if m.count == 0:
            self.upload = None
            self._replace(src, [], [])
            return
        self.upload = Upload(src[0], src[1], m.count)
        self._request(self.upload)

    def handle_mission_item_int(self, m, addr: Address) -> None:
        if self._not_mission(m):
            return
        self._item(m, legacy=False)

    def handle_mission_item(self, m, addr: Address) -> None:
        """Legacy float item: accepted like the INT one; further requests use MISSION_REQUEST."""
        if self._not_mission(m):
            return
        self._item(m, legacy=True)

    def _item(self, m, legacy: bool) -> None:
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
        it = Item.from_message(m)
        verdict = check_item(it)
        if not verdict.accepted:
            self._fail(up, verdict.result, f"item {m.seq} {_cmd(it.command)}")
            return
        up.items.append(it)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        start = self.ctx.view.pos_ned()
        conv = to_wire(up.items, self.ctx.cfg.home, self.ctx.cfg.cruise_speed, (float(start[0]), float(start[1])))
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
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"mission not stored: {err}")
                return
            try:
                rep = wire.Reply.decode(payload)
            except wire.WireError as exc:
                self._ack(*src, M.MAV_MISSION_ERROR)
                self.ctx.statustext(M.MAV_SEVERITY_ERROR, f"mission: bad reply ({exc})")
                return
            result = _REPLY[rep.result]
            if result == M.MAV_MISSION_ACCEPTED:
                self.mission = StoredMission(tuple(items), tuple(wire_items), mission_id)
                if self.store is not None:
                    try:
                        save_mission(self.store, self.mission)
                    except OSError as exc:
                        self.ctx.rlog("mission-store", logging.WARNING, "cannot write %s: %s", self.store, exc)
                self.reached_seq = -1
                self.current_seq = self.mission.wire_items[0].seq if self.mission.wire_items else 0
                self._ack(*src, result)  # (the controller's own event announces it)
                self.ctx.send_stream("MISSION_CURRENT")
            else:
                self._ack(*src, result)
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, "mission refused by the controller: "
                                    + (rep.text or rep.result.name.lower()))

        if self.ctx.remote is None:
            done(None, "no controller link")
            return
        self.ctx.remote.request(req.encode(), done)

    def tick(self, now: float) -> None:
        """Repeat an unanswered item request; give up after the retries."""
        up = self.upload
        if up is None or up.waiting_controller or now < up.deadline:
            return
        if up.retries >= MAX_RETRIES:
            self.upload = None
            self._ack(up.sysid, up.compid, M.MAV_MISSION_OPERATION_CANCELLED)
            self.ctx.statustext(M.MAV_SEVERITY_WARNING,
                                f"mission upload timed out at item {len(up.items)} of {up.count}")
            return
        up.retries += 1
        self._request(up)

    def handle_mission_ack(self, m, addr: Address) -> None:
        """The client cancels an upload with an error ack (acks after a download need nothing)."""
        up = self.upload
        if up is not None and (up.sysid, up.compid) == (m.get_srcSystem(), m.get_srcComponent()) \
                and not up.waiting_controller and getattr(m, "mission_type", MISSION) == MISSION:
            self.upload = None

    # --------------------------------------------------------------- download
    def handle_mission_request_list(self, m, addr: Address) -> None:
        if self._not_mission(m):
            return
        self.ctx.send(self.ctx.mav.mission_count_encode(m.get_srcSystem(), m.get_srcComponent(),
                                                        len(self.mission.items), MISSION))

    def _download(self, m, as_int: bool) -> None:
        if self._not_mission(m):
            return
        src = (m.get_srcSystem(), m.get_srcComponent())
        if not 0 <= m.seq < len(self.mission.items):
            self._ack(*src, M.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = self.mission.items[m.seq]
        self.ctx.send(it.to_int(m.seq, *src) if as_int else it.to_float(m.seq, *src))

    def handle_mission_request_int(self, m, addr: Address) -> None:
        self._download(m, True)

    def handle_mission_request(self, m, addr: Address) -> None:
        self._download(m, False)

    # ------------------------------------------------------- clear / current
    def handle_mission_clear_all(self, m, addr: Address) -> None:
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

    def handle_mission_write_partial_list(self, m, addr: Address) -> None:
        mt = getattr(m, "mission_type", MISSION)
        self._ack(m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, mt)
        self.ctx.statustext(M.MAV_SEVERITY_WARNING, "partial mission writes unsupported: upload the whole mission")

    def handle_mission_set_current(self, m, addr: Address) -> None:
        if self.ctx.remote is None:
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
                self.ctx.send_stream("MISSION_CURRENT")
            else:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"set current item {m.seq} refused: "
                                    + (rep.text if rep is not None and rep.text else err or "denied"))

        self.ctx.remote.request(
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
            self.ctx.send_stream("MISSION_CURRENT")
        reached = self.index_to_seq(new.mission_reached)
        if reached is None:
            if new.mission_reached < 0:
                self.reached_seq = -1  # restarted
            return
        if reached < self.reached_seq:
            self.reached_seq = -1
        first = self.reached_seq + 1
        for seq in range(first, reached + 1):
            if seq < len(self.mission.items) and is_home_entry(seq, self.mission.items[seq]):
                continue
            self.ctx.send(self.ctx.mav.mission_item_reached_encode(seq))
        self.reached_seq = max(self.reached_seq, reached)

    def controller_restarted(self) -> None:
        """A controller came back (it holds no mission): offer it the mission we hold, same id."""
        m = self.mission
        if not m.wire_items or self.ctx.remote is None:
            return
        req = wire.MissionRequest(m.mission_id, m.wire_items, self.ctx.cfg.cruise_speed)

        def done(payload: bytes | None, err: str) -> None:
            ok = False
            if payload is not None:
                try:
                    ok = wire.Reply.decode(payload).result == Result.ACCEPTED
                except wire.WireError:
                    ok = False
            if ok:
                self.ctx.statustext(M.MAV_SEVERITY_INFO, "mission handed to the restarted controller")
            else:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, "restarted controller did not take the mission: "
                                    + (err or "refused") + "; upload it again")

        self.ctx.remote.request(req.encode(), done)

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
        self.ctx.statustext(M.MAV_SEVERITY_INFO, f"mission of {len(m.items)} items restored")
        return True

    def current_for_telemetry(self) -> tuple[int, int, int]:
        """(seq, total, MISSION_STATE) for MISSION_CURRENT."""
        total = len(self.mission.items)
        if total == 0:
            return 0, 0, M.MISSION_STATE_NO_MISSION
        st = self.ctx.view.status
        last = total - 1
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
