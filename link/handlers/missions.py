"""The MAVLink mission protocol for its three mission types (mission, fence, rally points), with atomic uploads.

One code path serves MAV_MISSION_TYPE_MISSION, _FENCE and _RALLY; what
differs between them (which items each accepts, what the whole becomes for
the controller) is a :class:`link.mission.plans.PlanType`. Every message
carries ``mission_type`` back: MISSION_COUNT, MISSION_REQUEST(_INT),
MISSION_ITEM(_INT) and MISSION_ACK answer in the type they were asked in.
Another type is MAV_MISSION_UNSUPPORTED; MAV_MISSION_TYPE_ALL, meaningful
only to MISSION_CLEAR_ALL, is MAV_MISSION_INVALID elsewhere (PX4's answer).

Upload: MISSION_COUNT -> the vehicle asks for each item with
MISSION_REQUEST_INT (MISSION_REQUEST once the client has shown it speaks only
the legacy MISSION_ITEM) -> MISSION_ACK. More items than the type holds is
MAV_MISSION_NO_SPACE on the count alone. Each item is checked as it arrives
(:mod:`link.mission.checks`: command, frame, parameters, coordinates; a
fence's polygons against the items before) and a bad one ends the upload
with the matching MAV_MISSION_RESULT and a STATUSTEXT. An item of another
mission type during an upload ends it with MAV_MISSION_ERROR (PX4 does).
Out-of-sequence items are answered by asking again for the expected one;
duplicates are ignored; an unanswered request is repeated every 250 ms
(1500 ms for the first item), at most 5 times, then the upload is cancelled
(MAV_MISSION_OPERATION_CANCELLED). When the last item is in, the whole
upload is converted to local NED about home (:mod:`link.mission.convert`)
and offered to the controller (:class:`~controller.transport.wire.MissionRequest`,
:class:`~controller.transport.wire.FenceRequest` or
:class:`~controller.transport.wire.RallyRequest`); only if it accepts is the
held plan of that type replaced, and its :class:`~controller.transport.wire.Reply`
becomes the ack. So the mission, fence or rally points in force are
untouched by any failed, cancelled or refused upload. One transfer at a
time: a count from another client meanwhile is MAV_MISSION_DENIED.

Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT /
MISSION_REQUEST -> MISSION_ITEM_INT / MISSION_ITEM, exactly the items
uploaded, of the type asked. Clear: MISSION_CLEAR_ALL of one type (or a count
of 0) offers the controller the empty request of that type;
MAV_MISSION_TYPE_ALL clears all three (mission, fence, rally) and is acked
ACCEPTED when all three were, MAV_MISSION_ERROR otherwise, as PX4 does. Set
current: MISSION_SET_CURRENT (the mission). Partial writes:
MAV_MISSION_UNSUPPORTED (uploads are whole).

Mission items: what the vehicle's capability table says it flies
(:data:`controller.autopilot.mission.capability.CAPABILITY`, in MAVLink
numbers by :mod:`link.mission.mapping`): NAV_TAKEOFF (and NAV_VTOL_TAKEOFF),
NAV_WAYPOINT (param1 hold time becomes a loiter), NAV_SPLINE_WAYPOINT,
NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_DELAY, NAV_LAND (and
NAV_VTOL_LAND), NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED, DO_JUMP, and the
payload items a vehicle without a camera or gimbal flies past (camera
trigger, capture, gimbal, region of interest; :data:`link.mission.mapping.IGNORED_COMMANDS`),
announced once per accepted upload in one STATUSTEXT ``"N payload items
ignored: ..."``. Anything else is MAV_MISSION_UNSUPPORTED. Frames: GLOBAL /
GLOBAL_INT (altitude AMSL), GLOBAL_RELATIVE_ALT(_INT) (above home),
LOCAL_NED; the items without a position also MISSION. Latitude and
longitude 0, 0 (or NaN in the float message) in a global frame mean "here":
the previous item's horizontal position (for the first one, where the
vehicle is). Fence items: polygon vertices (inclusion, exclusion), circles
and a return point; rally points: NAV_RALLY_POINT; both in global frames
(:mod:`link.mission.checks` lists the results). Items are kept as
:class:`link.mission.item.Item`, so a download is bit-identical to the
upload (MISSION_ITEM_INT or MISSION_ITEM).

Home at seq 0: QGC WPL files, and MAVProxy's ``wp load``, carry home as item
0, a NAV_WAYPOINT in the absolute GLOBAL frame. Decision: an item 0 that is a
NAV_WAYPOINT in MAV_FRAME_GLOBAL or MAV_FRAME_GLOBAL_INT is the home entry: it
is stored and downloaded like any item but not flown, and it does not move
home (home is the simulation origin, ``--home``). Tools that do not send home
(MAVSDK, QGroundControl for PX4) use relative-altitude frames, so their item
0 is flown.

Restarts: the plans held are also written to ``--mission-store`` (a small
JSON file, :mod:`link.mission.store`), each time one is replaced. An adapter
restarted while the controller holds a mission adopts the stored plans only
when the mission's id (a hash of its content) is the one the controller's
status reports: that controller took the stored mission, fence and rally
points from this store's writer and never restarted since, so a stale file
is never served. (The status carries no fence or rally id: an adapter that
restarts while the controller holds a fence but no mission does not know the
fence again until it is uploaded again.) A controller that restarts is handed
the fence, then the rally points, then the mission the adapter holds, in that
order so the mission is judged against the fence, each with a STATUSTEXT; it
is handed them at its first status, and only if that status does not report
the mission held (a liveliness token that only flickered on a loaded machine
is the same controller, still flying the mission: handing it the mission
again would replace it and stop the vehicle in HOLD).

Progress: the controller's status reports the index of the item being flown
and the last one reached (indices into the items it was given); they are
mapped back to MAVLink sequence numbers for MISSION_CURRENT and
MISSION_ITEM_REACHED (one for every item passed, in order, none for home).

Over 500 lines: the MAVLink mission protocol is one state machine (upload, download, clear, partial
write, set current for the three mission types), as PX4's MavlinkMissionManager is one class.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Command, Mode, Result
from controller.transport import wire
from link.context import Address, LinkContext
from link.mission.checks import result_name
from link.mission.convert import is_home_entry
from link.mission.item import Item
from link.mission.plans import FENCE, MISSION, PLAN_TYPES, RALLY, PlanType
from link.mission.store import StoredPlan, load_plans, save_plans

__all__ = ["MissionProtocol", "MAX_COUNT", "FIRST_ITEM_TIMEOUT_S", "ITEM_TIMEOUT_S", "MAX_RETRIES"]

M = mavlink
FIRST_ITEM_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
MAX_COUNT = PLAN_TYPES[MISSION].max_count  # MAVLink items (incl. home); flyable items can only be fewer or equal
HANDOVER_ORDER = (FENCE, RALLY, MISSION)  # to a restarted controller: the mission last, judged against the fence

_REPLY = {
    Result.ACCEPTED: M.MAV_MISSION_ACCEPTED,
    Result.DENIED: M.MAV_MISSION_DENIED,
    Result.FAILED: M.MAV_MISSION_ERROR,
    Result.UNSUPPORTED: M.MAV_MISSION_UNSUPPORTED,
    Result.INVALID: M.MAV_MISSION_INVALID,
    Result.UNKNOWN: M.MAV_MISSION_ERROR,
    Result.NO_SPACE: M.MAV_MISSION_NO_SPACE,
    Result.TEMPORARILY_REJECTED: M.MAV_MISSION_DENIED,
}


@dataclass
class Upload:
    """An upload in progress: who, which type, how many, what came so far."""

    sysid: int
    compid: int
    count: int
    mission_type: int = MISSION
    items: list[Item] = field(default_factory=list)
    legacy: bool = False  # the client sent MISSION_ITEM: ask with MISSION_REQUEST
    deadline: float = 0.0
    retries: int = 0
    waiting_controller: bool = False


class MissionProtocol:
    """The mission protocol handlers, the plans held (mission, fence, rally), and the mission's progress."""

    def __init__(self, ctx: LinkContext) -> None:
        self.ctx = ctx
        self.store = Path(ctx.cfg.mission_store) if ctx.cfg.mission_store else None
        self._store_tried: set[int] = set()  # mission ids looked up in the store already
        self.plans: dict[int, StoredPlan] = {t: StoredPlan() for t in PLAN_TYPES}
        self.upload: Upload | None = None
        self.reached_seq = -1  # last MISSION_ITEM_REACHED sent
        self.current_seq = 0
        self.results: dict[int, int] = {}  # MAV_MISSION_RESULT -> count (for tests and reports)
        self._handover_pending = False  # a controller came back: hand it our plans at its first status

    @property
    def mission(self) -> StoredPlan:
        """The mission held (mission type MISSION)."""
        return self.plans[MISSION]

    # ---------------------------------------------------------- index <-> seq
    def seq_to_index(self, seq: int) -> int:
        """Index of the first controller item at or after MAVLink ``seq`` (0 when none)."""
        wire_items = self.mission.wire_items
        for i, w in enumerate(wire_items):
            if w.seq >= seq:
                return i
        return 0 if not wire_items else len(wire_items) - 1

    def index_to_seq(self, index: int) -> int | None:
        wire_items = self.mission.wire_items
        if 0 <= index < len(wire_items):
            return wire_items[index].seq
        return None

    # ---------------------------------------------------------------- sending
    def _ack(self, sysid: int, compid: int, result: int, mission_type: int = MISSION) -> None:
        self.results[result] = self.results.get(result, 0) + 1
        self.ctx.send(self.ctx.mav.mission_ack_encode(sysid, compid, result, mission_type))

    def _request(self, up: Upload) -> None:
        seq = len(up.items)
        if up.legacy:
            self.ctx.send(self.ctx.mav.mission_request_encode(up.sysid, up.compid, seq, up.mission_type))
        else:
            self.ctx.send(self.ctx.mav.mission_request_int_encode(up.sysid, up.compid, seq, up.mission_type))
        up.deadline = time.monotonic() + (FIRST_ITEM_TIMEOUT_S if seq == 0 else ITEM_TIMEOUT_S)

    def _fail(self, up: Upload, result: int, text: str = "") -> None:
        if self.upload is up:
            self.upload = None
        self._ack(up.sysid, up.compid, result, up.mission_type)
        msg = f"{PLAN_TYPES[up.mission_type].name} upload refused: {result_name(result)}" + (f" ({text})" if text else "")
        self.ctx.statustext(M.MAV_SEVERITY_WARNING, msg)

    def _plan_type(self, m) -> PlanType | None:
        """The type ``m`` is about; None (answered here: UNSUPPORTED, or INVALID for TYPE_ALL) when none of ours."""
        mt = getattr(m, "mission_type", MISSION)
        kind = PLAN_TYPES.get(mt)
        if kind is None:
            result = M.MAV_MISSION_INVALID if mt == M.MAV_MISSION_TYPE_ALL else M.MAV_MISSION_UNSUPPORTED
            self._ack(m.get_srcSystem(), m.get_srcComponent(), result, mt)
        return kind

    # ----------------------------------------------------------------- upload
    def handle_mission_count(self, m, addr: Address) -> None:
        kind = self._plan_type(m)
        if kind is None:
            return
        mt = kind.mission_type
        src = (m.get_srcSystem(), m.get_srcComponent())
        up = self.upload
        if up is not None and ((up.sysid, up.compid) != src or up.waiting_controller):
            self._ack(*src, M.MAV_MISSION_DENIED, mt)  # busy with another transfer
            return
        if m.count > kind.max_count:
            self.upload = None
            self._ack(*src, M.MAV_MISSION_NO_SPACE, mt)
            self.ctx.statustext(M.MAV_SEVERITY_WARNING,
                                f"{kind.name} of {m.count} items refused: at most {kind.max_count}")
            return
        if m.count == 0:
            self.upload = None
            self._clear(src, (mt,), mt)
            return
        self.upload = Upload(src[0], src[1], m.count, mt)
        self._request(self.upload)

    def handle_mission_item_int(self, m, addr: Address) -> None:
        self._item(m, legacy=False)

    def handle_mission_item(self, m, addr: Address) -> None:
        """Legacy float item: accepted like the INT one; further requests use MISSION_REQUEST."""
        self._item(m, legacy=True)

    def _item(self, m, legacy: bool) -> None:
        up = self.upload
        src = (m.get_srcSystem(), m.get_srcComponent())
        if up is None or (up.sysid, up.compid) != src:
            return  # stray (e.g. a late duplicate after the ack): nothing to answer
        if up.waiting_controller:
            return
        mt = getattr(m, "mission_type", MISSION)
        if mt != up.mission_type:
            self._fail(up, M.MAV_MISSION_ERROR, f"an item of mission type {mt} during the upload")
            return
        expected = len(up.items)
        if m.seq < expected:
            return  # a duplicate, answered before
        if m.seq != expected:
            self._request(up)  # out of sequence: ask again for the one we need
            return
        up.legacy = legacy
        kind = PLAN_TYPES[mt]
        it = Item.from_message(m)
        verdict = kind.check(it, up.items)
        if not verdict.accepted:
            self._fail(up, verdict.result, f"item {m.seq}: {verdict.text}")
            return
        up.items.append(it)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        start = self.ctx.view.pos_ned()
        conv = kind.convert(up.items, self.ctx.cfg.home, self.ctx.cfg.cruise_speed, (float(start[0]), float(start[1])))
        if conv.result != M.MAV_MISSION_ACCEPTED:
            self._fail(up, conv.result, conv.text)
            return
        up.waiting_controller = True

        def done(result: int, text: str) -> None:
            if self.upload is up:
                self.upload = None
            self._ack(*src, result, mt)
            if result == M.MAV_MISSION_ACCEPTED:
                note = kind.announce(up.items)
                if note:
                    self.ctx.statustext(M.MAV_SEVERITY_INFO, note)
            else:
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{kind.name} {text}")

        self._offer(kind, StoredPlan(tuple(up.items), conv.request, conv.plan_id), done)

    def _offer(self, kind: PlanType, plan: StoredPlan, done: Callable[[int, str], None]) -> None:
        """Offer ``plan`` to the controller; hold (and store) it only if it accepts; then ``done(result, why)``.

        ``why`` reads after the type's name: "not stored: no controller link",
        "refused by the controller: ...".
        """

        def answered(payload: bytes | None, err: str) -> None:
            if payload is None:
                done(M.MAV_MISSION_ERROR, f"not stored: {err}")
                return
            try:
                rep = wire.Reply.decode(payload)
            except wire.WireError as exc:
                done(M.MAV_MISSION_ERROR, f"not stored: bad reply ({exc})")
                return
            result = _REPLY[rep.result]
            if result == M.MAV_MISSION_ACCEPTED:
                self._hold(kind.mission_type, plan)  # (the controller's own event announces it)
            done(result, "refused by the controller: " + (rep.text or rep.result.name.lower()))

        if self.ctx.remote is None:
            answered(None, "no controller link")
            return
        self.ctx.remote.request(plan.request.encode(), answered)

    def _hold(self, mission_type: int, plan: StoredPlan) -> None:
        """``plan`` is now what the vehicle holds of its type: keep it, write the store, reset the progress."""
        self.plans[mission_type] = plan
        if self.store is not None:
            try:
                save_plans(self.store, self.plans)
            except OSError as exc:
                self.ctx.rlog("mission-store", logging.WARNING, "cannot write %s: %s", self.store, exc)
        if mission_type == MISSION:
            self.reached_seq = -1
            self.current_seq = plan.wire_items[0].seq if plan.wire_items else 0
            self.ctx.send_stream("MISSION_CURRENT")

    def tick(self, now: float) -> None:
        """Repeat an unanswered item request; give up after the retries."""
        up = self.upload
        if up is None or up.waiting_controller or now < up.deadline:
            return
        if up.retries >= MAX_RETRIES:
            self.upload = None
            self._ack(up.sysid, up.compid, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"{PLAN_TYPES[up.mission_type].name} upload timed out at "
                                                        f"item {len(up.items)} of {up.count}")
            return
        up.retries += 1
        self._request(up)

    def handle_mission_ack(self, m, addr: Address) -> None:
        """The client cancels an upload with an error ack (acks after a download need nothing)."""
        up = self.upload
        if up is not None and (up.sysid, up.compid) == (m.get_srcSystem(), m.get_srcComponent()) \
                and not up.waiting_controller and getattr(m, "mission_type", MISSION) == up.mission_type:
            self.upload = None

    # --------------------------------------------------------------- download
    def handle_mission_request_list(self, m, addr: Address) -> None:
        kind = self._plan_type(m)
        if kind is None:
            return
        self.ctx.send(self.ctx.mav.mission_count_encode(m.get_srcSystem(), m.get_srcComponent(),
                                                        len(self.plans[kind.mission_type].items), kind.mission_type))

    def _download(self, m, as_int: bool) -> None:
        kind = self._plan_type(m)
        if kind is None:
            return
        mt = kind.mission_type
        src = (m.get_srcSystem(), m.get_srcComponent())
        items = self.plans[mt].items
        if not 0 <= m.seq < len(items):
            self._ack(*src, M.MAV_MISSION_INVALID_SEQUENCE, mt)
            return
        it = items[m.seq]
        self.ctx.send(it.to_int(m.seq, *src, mt) if as_int else it.to_float(m.seq, *src, mt))

    def handle_mission_request_int(self, m, addr: Address) -> None:
        self._download(m, True)

    def handle_mission_request(self, m, addr: Address) -> None:
        self._download(m, False)

    # ------------------------------------------------------- clear / current
    def handle_mission_clear_all(self, m, addr: Address) -> None:
        mt = getattr(m, "mission_type", MISSION)
        src = (m.get_srcSystem(), m.get_srcComponent())
        if mt == M.MAV_MISSION_TYPE_ALL:
            types = tuple(PLAN_TYPES)
        elif mt in PLAN_TYPES:
            types = (mt,)
        else:
            self._ack(*src, M.MAV_MISSION_UNSUPPORTED, mt)
            return
        if self.upload is not None and (self.upload.sysid, self.upload.compid) != src:
            self._ack(*src, M.MAV_MISSION_DENIED, mt)
            return
        self.upload = None
        self._clear(src, types, mt)

    def _clear(self, src, types: tuple[int, ...], ack_type: int) -> None:
        """Offer the controller the empty plan of each of ``types`` in turn, then one ack.

        The ack is ACCEPTED when every type was cleared; otherwise the one
        type's refusal, or MAV_MISSION_ERROR for several (PX4).
        """
        refused: list[tuple[int, str]] = []

        def next_one(k: int) -> None:
            if k == len(types):
                if not refused:
                    self._ack(*src, M.MAV_MISSION_ACCEPTED, ack_type)
                    return
                self._ack(*src, refused[0][0] if len(types) == 1 else M.MAV_MISSION_ERROR, ack_type)
                self.ctx.statustext(M.MAV_SEVERITY_WARNING, "clear: " + "; ".join(text for _, text in refused))
                return
            kind = PLAN_TYPES[types[k]]

            def done(result: int, text: str) -> None:
                if result != M.MAV_MISSION_ACCEPTED:
                    refused.append((result, f"{kind.name} {text}"))
                next_one(k + 1)

            self._offer(kind, StoredPlan((), kind.cleared(), 0), done)

        next_one(0)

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
        """Turn the controller's progress into MISSION_CURRENT / MISSION_ITEM_REACHED (and hand over after a restart)."""
        if self._handover_pending:
            self._handover(new)
        if new.mission_id != self.mission.plan_id:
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
        items = self.mission.items
        for seq in range(first, reached + 1):
            if seq < len(items) and is_home_entry(seq, items[seq]):
                continue
            self.ctx.send(self.ctx.mav.mission_item_reached_encode(seq))
        self.reached_seq = max(self.reached_seq, reached)

    def controller_restarted(self) -> None:
        """A controller's liveliness came back: hand it what we hold once its first status says it holds nothing.

        A restarted controller reports no mission (id 0); one whose token only
        flickered (a loaded machine) still reports ours and keeps everything:
        handing it the mission again would replace the one it flies (and stop
        it in HOLD), so it is not handed anything.
        """
        self._handover_pending = True

    def _handover(self, st: wire.StatusMsg) -> None:
        """The first status after a controller came back: hand it the fence, the rally points and the mission."""
        self._handover_pending = False
        if self.mission.plan_id != 0 and st.mission_id == self.mission.plan_id:
            return  # the same controller: it never lost what we hold
        todo = [t for t in HANDOVER_ORDER if self.plans[t].request is not None and self.plans[t].items]
        if self.ctx.remote is None:
            return

        def next_one(k: int) -> None:
            if k == len(todo):
                return
            kind, plan = PLAN_TYPES[todo[k]], self.plans[todo[k]]
            if kind.mission_type == MISSION:  # the mission's own cruise speed is the adapter's --cruise-speed
                req = plan.request
                plan = StoredPlan(plan.items, wire.MissionRequest(req.mission_id, req.items, cruise_speed=self.ctx.cfg.cruise_speed),
                                  plan.plan_id)

            def done(result: int, text: str) -> None:
                if result == M.MAV_MISSION_ACCEPTED:
                    self.ctx.statustext(M.MAV_SEVERITY_INFO, f"{kind.name} handed to the restarted controller")
                else:
                    self.ctx.statustext(M.MAV_SEVERITY_WARNING, f"restarted controller did not take the {kind.name} "
                                        f"({text}); upload it again")
                next_one(k + 1)

            self._offer(kind, plan, done)

        next_one(0)

    def _adopt(self, st: wire.StatusMsg) -> bool:
        """After a restart: take the stored plans if the stored mission is the one the controller flies."""
        if self.store is None or st.mission_id == 0 or st.mission_id in self._store_tried or self.upload:
            return False
        self._store_tried.add(st.mission_id)
        plans = load_plans(self.store)
        if plans is None or MISSION not in plans or plans[MISSION].plan_id != st.mission_id:
            return False
        for t in PLAN_TYPES:
            self.plans[t] = plans.get(t, StoredPlan())
        seq = self.index_to_seq(st.mission_reached)
        self.reached_seq = seq if seq is not None else -1  # no replay of what was reached before
        self.current_seq = self.index_to_seq(st.mission_current) or 0
        held = ", ".join(f"{len(self.plans[t].items)} {PLAN_TYPES[t].name} items" for t in PLAN_TYPES)
        self.ctx.statustext(M.MAV_SEVERITY_INFO, f"restored from the store: {held}")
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
        elif st is not None and st.mission_id == self.mission.plan_id and st.mode == Mode.MISSION:
            state = M.MISSION_STATE_ACTIVE
        elif self.reached_seq >= 0:
            state = M.MISSION_STATE_PAUSED
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return self.current_seq, total, state
