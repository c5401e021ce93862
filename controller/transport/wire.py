"""The wire schema: every message exchanged over zenoh.

One module, imported by all three processes (simulator, controller, MAVLink
adapter). Messages are compact little-endian binary records behind a 4-byte
header ``b"VT" | version | type``. Each record is a frozen dataclass whose
field annotations are its layout (:mod:`controller.transport.schema` makes
the struct format, the encoder and the decoder from them: fixed fields in the
head in declaration order, texts and repeated elements after it). Decoding
checks the header, the length, that every float is finite (or NaN where a
field says "not given"), every enum and bound; anything else raises
:class:`WireError`, so a malformed or non-finite message never reaches the
plant or the control law. ``python -m controller.transport.wire`` prints every
record's layout.

Frames and units: positions and velocities in the local NED frame about home
(m, m/s); attitude as MRPs with ``R = C(sigma)^T`` body FRD to NED (see
:mod:`controller.math.mrp`); rates and torques in the body frame (rad/s, N m);
thrust along ``-z_body`` (N); time in simulated seconds.

The lockstep's hot path (the state out, the command back) packs and unpacks
with the records' own head structs (:data:`STATE_BODY`, :data:`COMMAND_BODY`)
without building a dataclass: :func:`encode_state`, :func:`encode_sensed_state`,
:func:`decode_sensed_into`; ``tests/test_wire.py`` checks they make the same
bytes as the records.

Over 500 lines on purpose: every record of the schema is here, in one module, so the three processes
import one schema and ``tests/test_boundaries.py`` can check that nobody packs a message of its own.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from controller.model import measurements as _m
from controller.model.enums import Command, ItemKind, Mode, Result, Severity, SimState, StatusFlag
from controller.transport.schema import (
    U8, U16, U32, U64, I32, Annotated, Bool, Bytes, Enum, Flags, Float, Group, Many, OptionalFloat, Spec, Text,
    Vector, Via, WireError, codec_of, layout,
)

__all__ = [
    "WireError",
    "StateMsg",
    "CommandMsg",
    "StatusMsg",
    "SimStatusMsg",
    "EventMsg",
    "CommandRequest",
    "MissionItem",
    "MissionRequest",
    "ParamOp",
    "ParamRequest",
    "ParamReply",
    "Reply",
    "ManualControlMsg",
    "BatteryMsg",
    "GroundLinkMsg",
    "FollowTargetMsg",
    "MAX_TARGET_SPEED",
    "SETPOINT_RECORDS",
    "FenceRequest",
    "MAX_FENCE_VERTICES",
    "OffboardSetpointMsg",
    "AttitudeSetpointMsg",
    "RallyRequest",
    "MAX_RALLY_POINTS",
    "ClockOp",
    "ClockRequest",
    "ClockReply",
    "StatusRequest",
    "FlushRequest",
    "FlightCheckRequest",
    "FlightCheckReply",
    "decode",
    "encode_state",
    "VERSION",
    "MAGIC",
    "MAX_MISSION_ITEMS",
    "STATE_BODY",
    "COMMAND_BODY",
    "SensedStateMsg",
    "encode_sensed_state",
    "decode_sensed_into",
    "EstimatorStatusMsg",
    "FailureRequest",
    "RECORDS",
    "LogListRequest",
    "LogListReply",
    "LogDataRequest",
    "LogDataReply",
    "LogEraseRequest",
    "MAX_LOG_ENTRIES",
    "MAX_LOG_CHUNK",
]

VERSION = 4  # 2: StateMsg.t_next; 3: seven command parameters, MissionItem.param2, manual control, rally points;
#             4: StatusMsg desired attitude and flags
MAGIC = b"VT"
_HEADER = struct.Struct("<2sBB")

#: Every message class by its type number (the header's fourth byte).
RECORDS: dict[int, type] = {}


def _message(type_id: int):
    """Register a record under ``type_id`` and give it ``encode`` / ``decode`` made from its annotations."""

    def register(cls):
        if type_id in RECORDS:  # two messages with one number: a merge that went wrong
            raise ValueError(f"message type {type_id} is both {RECORDS[type_id].__name__} and {cls.__name__}")
        codec = codec_of(cls)
        head = _HEADER.pack(MAGIC, VERSION, type_id)

        def bad_header(buf):
            _body(buf, cls)
            raise WireError(f"{cls.__name__}: bad header")  # pragma: no cover (_body raised)

        codec.frame(head, bad_header)
        cls.TYPE = type_id
        cls._HEAD = head
        cls.BODY = codec.head
        if "encode" not in cls.__dict__:
            cls.encode = codec.encode_message  # the header, then the body the annotations lay out
        if "decode" not in cls.__dict__:
            cls.decode = staticmethod(codec.decode_message)  # the message in a payload, or WireError
        RECORDS[type_id] = cls
        return cls

    return register


def _body(buf, cls) -> memoryview:
    if len(buf) < _HEADER.size:
        raise WireError(f"{cls.__name__}: {len(buf)}-byte payload is shorter than the header")
    magic, version, type_id = _HEADER.unpack_from(buf, 0)
    if magic != MAGIC:
        raise WireError(f"{cls.__name__}: bad magic {magic!r}")
    if version != VERSION:
        raise WireError(f"{cls.__name__}: schema version {version}, expected {VERSION}")
    if type_id != cls.TYPE:
        name = RECORDS[type_id].__name__ if type_id in RECORDS else f"type {type_id}"
        raise WireError(f"expected {cls.__name__}, got {name}")
    return memoryview(buf)[_HEADER.size:]


def decode(buf):
    """Decode any message by its header's type."""
    if len(buf) < _HEADER.size:
        raise WireError("payload shorter than the header")
    type_id = buf[3]
    cls = RECORDS.get(type_id)
    if cls is None:
        raise WireError(f"unknown message type {type_id}")
    return cls.decode(buf)


_STATE_UNITS = "POS m, VEL m/s, SIGMA (MRP) 1, OMEGA rad/s, THRUST N, TORQUE N m"


def _zeros3() -> np.ndarray:
    return np.zeros(3)


# --------------------------------------------------------------------------
# Lockstep messages (hot path)
# --------------------------------------------------------------------------
@_message(1)
@dataclass(frozen=True)
class StateMsg:
    """Plant state for step ``seq``, published by the simulator each control period.

    ``t_next`` announces when the next state is taken (the end of this control
    period), so a controller can sample its reference for it while it waits;
    nan when the sender does not say.
    """

    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated
    x: Annotated[np.ndarray, Vector(16, _STATE_UNITS)]  # layout POS, VEL, SIGMA, OMEGA, THRUST, TORQUE
    on_ground: Annotated[bool, Bool()] = False
    t_next: Annotated[float, Float("s", allow="nan")] = math.nan  # simulated time of state seq + 1; nan: not said


STATE_BODY = StateMsg.BODY  # the bodies after the 4-byte header, for hot-path decoders
_STATE_HEAD = StateMsg._HEAD


def encode_state(seq: int, t: float, x: np.ndarray, on_ground: bool, t_next: float = math.nan) -> bytes:
    """The payload of ``StateMsg(seq, t, x, on_ground, t_next)`` (hot path: one pack)."""
    return _STATE_HEAD + STATE_BODY.pack(seq, t, *x.tolist(), on_ground, t_next)


@_message(2)
@dataclass(frozen=True)
class CommandMsg:
    """Actuator setpoint for step ``seq``: the controller's reply to ``StateMsg(seq)``."""

    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated time of the state it answers
    thrust: Annotated[float, Float("N")]  # T_d
    torque_body: Annotated[tuple[float, float, float], Vector(3, "N m")]  # tau_d


COMMAND_BODY = CommandMsg.BODY


# --------------------------------------------------------------------------
# Controller status (to the ground)
# --------------------------------------------------------------------------
@_message(3)
@dataclass(frozen=True)
class StatusMsg:
    """What the controller is doing, for telemetry (decimated, not lockstep).

    ``thrust_norm`` and ``flags`` are keyword-only: they end the record on the wire in this order.
    """

    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]
    mode: Annotated[Mode, Enum(Mode)]
    armed: Annotated[bool, Bool()]
    mission_id: Annotated[int, U32("id")]  # of the mission the controller holds (0: none)
    mission_current: Annotated[int, I32("index")]  # of the item being flown, -1 none
    mission_reached: Annotated[int, I32("index")]  # last item reached, -1 none
    reference: Annotated[np.ndarray, Vector(18, "REF_* layout (controller.model.state)")]
    dist_accel_ned: Annotated[np.ndarray, Vector(3, "m/s^2")]  # ESO estimate of the translational disturbance
    dist_rot: Annotated[np.ndarray, Vector(3, "rad/s^2")]  # ESO estimate of the rotational disturbance
    thrust_d: Annotated[float, Float("N")]
    torque_d_body: Annotated[np.ndarray, Vector(3, "N m")]
    target_ned: Annotated[np.ndarray, Vector(3, "m")] = field(default_factory=_zeros3)  # go-to, return, orbit
    orbit_radius: Annotated[float, Float("m")] = 0.0  # > 0 clockwise; 0: not orbiting
    sigma_d: Annotated[np.ndarray, Vector(3, "1 (MRP)")] = field(default_factory=_zeros3)  # desired attitude
    omega_d_body: Annotated[np.ndarray, Vector(3, "rad/s")] = field(default_factory=_zeros3)  # desired body rate
    # thrust_d as PX4 normalises it: MPC_THR_HOVER at the nominal hover, in [0, 1]
    thrust_norm: Annotated[float, Float("1")] = field(default=0.0, kw_only=True)
    flags: Annotated[StatusFlag, Flags(StatusFlag)] = field(default=StatusFlag(0), kw_only=True)


@_message(4)
@dataclass(frozen=True)
class SimStatusMsg:
    """The simulator's clock and health, about twice a second of wall time."""

    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated
    state: Annotated[SimState, Enum(SimState)]
    speed: Annotated[float, Float("x real time")]  # requested pacing (0 = as fast as lockstep allows)
    realtime_factor: Annotated[float, Float("x real time")]  # simulated s per wall s, measured


@_message(5)
@dataclass(frozen=True)
class EventMsg:
    """A line for the ground station (STATUSTEXT): mode changes, faults."""

    severity: Annotated[Severity, Enum(Severity)]
    source: Annotated[str, Text(32)]  # "sim", "controller", "link"
    text: Annotated[str, Text(200)]


# --------------------------------------------------------------------------
# Requests to the controller (zenoh queries on Keys.request) and replies
# --------------------------------------------------------------------------
_P = "as Command says"


@_message(10)
@dataclass(frozen=True)
class CommandRequest:
    """A vehicle command (:class:`~controller.model.enums.Command` says what ``p1`` .. ``p7`` are);
    answered with a :class:`Reply`. NaN parameters are unset; infinities are refused."""

    command: Annotated[Command, Enum(Command)]
    force: Annotated[bool, Bool()] = False
    p1: Annotated[float, Float(_P, allow="nan")] = 0.0
    p2: Annotated[float, Float(_P, allow="nan")] = 0.0
    p3: Annotated[float, Float(_P, allow="nan")] = 0.0
    p4: Annotated[float, Float(_P, allow="nan")] = 0.0
    p5: Annotated[float, Float(_P, allow="nan")] = 0.0
    p6: Annotated[float, Float(_P, allow="nan")] = 0.0
    p7: Annotated[float, Float(_P, allow="nan")] = 0.0

    @property
    def params(self) -> tuple[float, ...]:
        return (self.p1, self.p2, self.p3, self.p4, self.p5, self.p6, self.p7)


MAX_MISSION_ITEMS = 500


@dataclass(frozen=True)
class MissionItem:
    """One mission item, already converted to local NED about home (an element of :class:`MissionRequest`)."""

    kind: Annotated[ItemKind, Enum(ItemKind)]
    seq: Annotated[int, U16("index")]  # the MAVLink sequence number it came from (for MISSION_ITEM_REACHED)
    pos_ned: Annotated[tuple[float, float, float], Vector(3, "m")] = (0.0, 0.0, 0.0)
    # LOITER_TIME, DELAY: s; CHANGE_SPEED: m/s; LOITER_TURNS: turns; JUMP: repeats
    param: Annotated[float, Float("s, m/s, turns or repeats (by kind)")] = 0.0
    yaw: Annotated[float, OptionalFloat("rad", flag="has_yaw")] = 0.0  # used only when has_yaw (NaN on the wire)
    has_yaw: bool = False
    # LOITER_TURNS: radius, m (> 0 clockwise); JUMP: the index jumped to
    param2: Annotated[float, Float("m or index (by kind)")] = 0.0


@_message(11)
@dataclass(frozen=True)
class MissionRequest:
    """Replace the controller's mission, whole; answered with a :class:`Reply`.

    ``cruise_speed`` is keyword-only: it comes before the items on the wire.
    """

    mission_id: Annotated[int, U32("id")]
    cruise_speed: Annotated[float, Float("m/s")] = field(default=2.0, kw_only=True)  # until a CHANGE_SPEED item
    items: Annotated[tuple[MissionItem, ...], Many(MissionItem, max=MAX_MISSION_ITEMS)] = ()


class ParamOp(enum.IntEnum):
    LIST = 1
    GET = 2
    SET = 3


_PARAM_UNIT = "the parameter's (its table)"


@_message(12)
@dataclass(frozen=True)
class ParamRequest:
    """Read or write parameters; answered with a :class:`ParamReply`. A SET's value must be finite."""

    op: Annotated[ParamOp, Enum(ParamOp)]
    name: Annotated[str, Text(16)] = ""  # MAVLink param_id
    value: Annotated[float, Float(_PARAM_UNIT, allow="any")] = 0.0

    @classmethod
    def check_wire(cls, kw: dict, what: str) -> None:
        if kw["op"] == ParamOp.SET and not math.isfinite(kw["value"]):
            raise WireError(f"{what}: value non-finite or out-of-range")


@_message(13)
@dataclass(frozen=True)
class ParamReply:
    """Result of a :class:`ParamRequest` and the parameters it concerns ``(name, value)``, in table order."""

    result: Annotated[Result, Enum(Result)]
    params: Annotated[tuple[tuple[str, float], ...], Many(Group(Text(16), Float(_PARAM_UNIT, allow="any")))] = ()
    text: Annotated[str, Text(200)] = ""


@_message(14)
@dataclass(frozen=True)
class Reply:
    """Result of a :class:`CommandRequest` or :class:`MissionRequest`."""

    result: Annotated[Result, Enum(Result)]
    text: Annotated[str, Text(200)] = ""


# --------------------------------------------------------------------------
# Streams from the ground (link -> controller, on Keys.setpoint)
# --------------------------------------------------------------------------
_STICK = Float("1 (stick)", lo=-1.0, hi=1.0)


@_message(15)
@dataclass(frozen=True)
class ManualControlMsg:
    """A ground station's sticks (MAVLink MANUAL_CONTROL), each normalised to [-1, 1].

    ``x`` forward (pitch stick), ``y`` right (roll stick), ``z`` up (throttle
    stick, 0 centred), ``r`` turn right (yaw stick), ``buttons`` as sent.
    """

    x: Annotated[float, _STICK]
    y: Annotated[float, _STICK]
    z: Annotated[float, _STICK]
    r: Annotated[float, _STICK]
    buttons: Annotated[int, U16("bits", wrap=True)] = 0


_NAN3 = (math.nan, math.nan, math.nan)


@_message(17)
@dataclass(frozen=True)
class OffboardSetpointMsg:
    """An offboard setpoint, NED about home (the link has resolved the frame and checked the type mask).

    Each of ``pos_ned``, ``vel_ned``, ``acc_ned`` (per axis), ``yaw`` and
    ``yaw_rate`` is NaN when not given; infinities are refused.
    """

    pos_ned: Annotated[tuple[float, float, float], Vector(3, "m", allow="nan")] = _NAN3
    vel_ned: Annotated[tuple[float, float, float], Vector(3, "m/s", allow="nan")] = _NAN3
    acc_ned: Annotated[tuple[float, float, float], Vector(3, "m/s^2", allow="nan")] = _NAN3
    yaw: Annotated[float, Float("rad", allow="nan")] = math.nan
    yaw_rate: Annotated[float, Float("rad/s", allow="nan")] = math.nan


@_message(18)
@dataclass(frozen=True)
class AttitudeSetpointMsg:
    """An offboard attitude setpoint: the MRP of ``R_d`` (NaN: rates only), body rates (rad/s, NaN: not
    given) and the collective thrust, normalised to [0, 1] as PX4 takes it."""

    sigma: Annotated[tuple[float, float, float], Vector(3, "1 (MRP)", allow="nan")] = _NAN3
    rates_body: Annotated[tuple[float, float, float], Vector(3, "rad/s", allow="nan")] = _NAN3
    thrust: Annotated[float, Float("1", lo=0.0, hi=1.0)] = 0.0

    @classmethod
    def check_wire(cls, kw: dict, what: str) -> None:
        if any(math.isnan(a) for a in kw["sigma"]) and any(math.isnan(a) for a in kw["rates_body"]):
            raise WireError(f"{what}: neither an attitude nor body rates")


@_message(19)
@dataclass(frozen=True)
class BatteryMsg:
    """The simulated pack (sim -> controller, link), every 0.1 s of simulated time."""

    t: Annotated[float, Float("s")]  # simulated
    voltage_v: Annotated[float, Float("V", lo=0.0)]  # terminal
    current_a: Annotated[float, Float("A")]  # drawn
    remaining: Annotated[float, Float("1 (state of charge)", lo=0.0, hi=1.0)]
    used_mah: Annotated[float, Float("mAh")]  # since the start
    cells: Annotated[float, Float("cells in series", lo=1.0)]


@_message(20)
@dataclass(frozen=True)
class GroundLinkMsg:
    """The link heard a ground station's HEARTBEAT (link -> controller, on Keys.setpoint): the data link lives."""

    sysid: Annotated[int, U8("MAVLink system id", wrap=True)] = 255


MAX_TARGET_SPEED = 100.0  # m/s per axis: no target a vehicle follows is faster; a larger value is a bad field


@_message(28)
@dataclass(frozen=True)
class FollowTargetMsg:
    """Where the target to follow is and how it moves (MAVLink FOLLOW_TARGET), NED about home.

    The link has converted latitude, longitude and altitude (AMSL) about home and checked every field the
    vehicle reads; the controller stamps it with the simulated time it arrived (PX4 does the same).
    """

    pos_ned: Annotated[tuple[float, float, float], Vector(3, "m")]
    vel_ned: Annotated[tuple[float, float, float], Vector(3, "m/s", lo=-MAX_TARGET_SPEED, hi=MAX_TARGET_SPEED)] = (
        0.0, 0.0, 0.0)


#: The records the link streams to the controller on ``Keys.setpoint`` (the controller takes nothing else there).
SETPOINT_RECORDS: tuple[type, ...] = (ManualControlMsg, OffboardSetpointMsg, AttitudeSetpointMsg, GroundLinkMsg,
                                      FollowTargetMsg)


MAX_FENCE_VERTICES = 500


@dataclass(frozen=True)
class _FenceZoneRecord:
    """How a fence zone ``(inclusion, vertices_ne, radius)`` is laid out: its shape byte first."""

    shape: Annotated[int, U8("1 circle (radius > 0, one vertex: the centre), else a polygon")]
    inclusion: Annotated[bool, Bool()]
    vertices_ne: Annotated[tuple[tuple[float, float], ...], Many(Vector(2, "m"), max=MAX_FENCE_VERTICES)]
    radius: Annotated[float, Float("m")]  # a polygon's is 0 whatever the bytes say


_ZONE = Via(_FenceZoneRecord,
            lambda z: _FenceZoneRecord(1 if z[2] > 0 else 0, z[0], tuple(z[1]), z[2]),
            lambda r: (r.inclusion, r.vertices_ne, r.radius if r.shape == 1 else 0.0))


@_message(21)
@dataclass(frozen=True)
class FenceRequest:
    """Replace the geofence whole (NED about home, m); answered with a :class:`Reply`.

    ``zones``: ``(inclusion, vertices_ne, radius)``: a polygon (``radius`` 0,
    three or more vertices) or a circle (one vertex, the centre, and its
    ``radius`` > 0); at most :data:`MAX_FENCE_VERTICES` vertices in all.
    ``return_ned``: the fence's return point (NaN: none).
    """

    zones: Annotated[tuple[tuple[bool, tuple[tuple[float, float], ...], float], ...], Many(_ZONE)] = ()
    return_ned: Annotated[tuple[float, float, float], Vector(3, "m", allow="nan")] = _NAN3

    def check_encode(self) -> None:
        self._check_vertices(sum(len(z[1]) for z in self.zones), "")

    @classmethod
    def check_wire(cls, kw: dict, what: str) -> None:
        cls._check_vertices(sum(len(z[1]) for z in kw["zones"]), f"{what}: ")

    @staticmethod
    def _check_vertices(n: int, prefix: str) -> None:
        if n > MAX_FENCE_VERTICES:
            raise WireError(f"{prefix}{n} vertices, at most {MAX_FENCE_VERTICES}")


MAX_RALLY_POINTS = 50


@_message(16)
@dataclass(frozen=True)
class RallyRequest:
    """Replace the rally points (NED about home, m) whole; answered with a :class:`Reply`."""

    points: Annotated[tuple[tuple[float, float, float], ...], Many(Vector(3, "m"), max=MAX_RALLY_POINTS)] = ()


# --------------------------------------------------------------------------
# Clock control (test harness -> sim, queries on Keys.clock) and snapshots
# --------------------------------------------------------------------------
class ClockOp(enum.IntEnum):
    """What a :class:`ClockRequest` asks of the simulator's clock."""

    STATUS = 1  # only say where the clock is
    RUN = 2  # integrate ``steps`` more control periods, then stand still (answered when it does)
    PAUSE = 3  # stand still at the next control period (answered when it does)
    FREE = 4  # run on without a limit (answered at once)
    RUN_TO = 5  # integrate up to step ``steps`` (absolute), then stand still: the same request twice does it once


@_message(22)
@dataclass(frozen=True)
class ClockRequest:
    """Control the simulator's clock (lockstep gate); answered with a :class:`ClockReply`.

    ``speed``: the pacing from now on (0: as fast as lockstep allows, 1: wall
    clock), NaN: unchanged. ``steps`` is used by RUN and RUN_TO only.
    """

    op: Annotated[ClockOp, Enum(ClockOp)]
    # control periods to integrate (RUN), or the step to stand at (RUN_TO); more is more than any run
    steps: Annotated[int, U64("steps", hi=2**40)] = 0
    speed: Annotated[float, Float("x real time", allow="nan", lo=0.0)] = math.nan


@_message(23)
@dataclass(frozen=True)
class ClockReply:
    """Where the simulator's clock stands: step ``seq`` at ``t``, the true state ``x`` of that step.

    ``paused``: the clock stands still at ``seq`` (state ``seq`` was answered
    by the controller and is not integrated yet); otherwise it runs and
    ``seq``, ``t``, ``x`` are a snapshot. ``result`` is not ACCEPTED when the
    request was refused or cut short (the simulator stopped), ``text`` says why.
    """

    result: Annotated[Result, Enum(Result)]
    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated
    paused: Annotated[bool, Bool()]
    x: Annotated[np.ndarray, Vector(16, _STATE_UNITS)]  # layout POS, VEL, SIGMA, OMEGA, THRUST, TORQUE
    on_ground: Annotated[bool, Bool()] = False
    text: Annotated[str, Text(200)] = ""


@_message(26)
@dataclass(frozen=True)
class FlightCheckRequest:
    """Run the clock to step ``steps`` (absolute), looking every ``every`` steps from the step it stands at
    whether the flight of a mission of ``items`` items is over (:mod:`sitl.runtime.flight_check`); stand still
    at the first step where it is. Answered with a :class:`FlightCheckReply` when the clock stands.

    ``airborne``: the asker has seen the vehicle flying already; ``speed`` as :class:`ClockRequest`'s.
    """

    steps: Annotated[int, U64("step", hi=2**40)]
    every: Annotated[int, U64("steps", hi=2**40)]  # 0 is refused by the simulator (INVALID)
    items: Annotated[int, U32("items")]
    airborne: Annotated[bool, Bool()] = False
    speed: Annotated[float, Float("x real time", allow="nan", lo=0.0)] = math.nan


@_message(27)
@dataclass(frozen=True)
class FlightCheckReply:
    """Where the clock stands after a :class:`FlightCheckRequest` (as :class:`ClockReply` says it) and why:
    ``over``, the flight is over there (else the step asked for was reached); ``airborne``, the vehicle was
    flying at one of the looks (or the asker had seen it)."""

    result: Annotated[Result, Enum(Result)]
    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated
    paused: Annotated[bool, Bool()]
    x: Annotated[np.ndarray, Vector(16, _STATE_UNITS)]  # layout POS, VEL, SIGMA, OMEGA, THRUST, TORQUE
    on_ground: Annotated[bool, Bool()] = False
    over: Annotated[bool, Bool()] = False
    airborne: Annotated[bool, Bool()] = False
    looks: Annotated[int, U32("looks")] = 0  # the clock's looks in this run
    text: Annotated[str, Text(200)] = ""


@_message(24)
@dataclass(frozen=True)
class StatusRequest:
    """Ask the controller for its :class:`StatusMsg` now (on ``Keys.request``): exact at a standing clock."""


@_message(25)
@dataclass(frozen=True)
class FlushRequest:
    """Write the full-rate record so far to disk (controller on ``Keys.request``, simulator on ``Keys.clock``);
    answered with a :class:`Reply` whose text is the number of rows written."""


# --------------------------------------------------------------------------
# Sensors on the lockstep: the state and the period's sensor samples in one message
# --------------------------------------------------------------------------
_SENSOR_HEAD = struct.Struct("<4B3x")  # IMU samples, flags, GPS fix type, GPS satellites; then the doubles
_FLAG_BITS = 127
_MAX_FIX = 8  # MAVLink GPS_FIX_TYPE: 0 .. 8


class _Measurements(Spec):
    """The sensor block of :mod:`controller.model.measurements` on the wire (the tail of a ``SensedStateMsg``).

    4 bytes (IMU sample count, flags, GPS fix type, satellites) and 3 of
    padding, then float64: ``7 n`` IMU values, GPS (t, pos 3, vel 3, eph, epv,
    hdop, vdop), baro (t, Pa, deg C), mag (t, 3 gauss). Read back by one numba
    kernel (:func:`controller.model.measurements.fill_checked`) that checks
    every value: finite, counts and enums in range, every sample no later
    than the state's ``t``, IMU times in order, accuracies not negative, a
    positive pressure.
    """

    tail = True
    unit = "controller.model.measurements"

    def write_tail(self, meas, parts: list) -> None:
        n = int(meas[_m.M_N_IMU])
        g = _m.M_GPS
        parts.append(_SENSOR_HEAD.pack(n, int(meas[_m.M_FLAGS]), int(meas[g + _m.G_FIX]), int(meas[g + _m.G_SATS])))
        parts.append(meas[_m.M_IMU:_m.M_IMU + _m.IMU_STRIDE * n].tobytes())
        parts.append(meas[g:g + 11].tobytes())
        parts.append(meas[_m.M_BARO:_m.M_MAG + _m.MAG_SIZE].tobytes())

    def read_tail(self, buf, off: int, kw: dict, what: str):
        meas = _m.empty_measurements()
        return meas, fill_measurements(buf, off, kw["t"], meas, what, exact=False)

    def describe(self) -> str:
        return "u8 IMU count, u8 flags, u8 fix, u8 satellites, 3 pad, f64[7 n + 18]"


def fill_measurements(buf, off: int, t: float, meas: np.ndarray, what: str, exact: bool = True) -> int:
    """Check the sensor block at ``off`` in ``buf`` (samples of a state at ``t``) and copy it into ``meas``.

    Returns the offset after it; with ``exact`` the block must end the buffer.
    Raises :class:`WireError` and leaves ``meas`` untouched for a block that fails.
    """
    if off + _SENSOR_HEAD.size > len(buf):
        raise WireError(f"{what}: truncated")
    n, flags, fix, sats = _SENSOR_HEAD.unpack_from(buf, off)
    if n > _m.MAX_IMU:
        raise WireError(f"{what}: {n} IMU samples, at most {_m.MAX_IMU}")
    start = off + _SENSOR_HEAD.size
    count = _m.IMU_STRIDE * n + _m.WIRE_DOUBLES_FIXED
    end = start + 8 * count
    if len(buf) < end or (exact and len(buf) != end):
        raise WireError(f"{what}: {len(buf)} bytes for {n} IMU samples, expected {end}")
    if flags > _FLAG_BITS or fix > _MAX_FIX:
        raise WireError(f"{what}: flags {flags} or GPS fix type {fix} out of range")
    err = _m.fill_checked(np.frombuffer(buf, "<f8", count, start), n, flags, fix, sats, t, meas)
    if err:
        raise WireError(f"{what}: {_m.FILL_ERRORS[err]}")
    return end


@_message(30)  # 30 and up: sensors and estimation
@dataclass(frozen=True)
class SensedStateMsg:
    """:class:`StateMsg` plus the sensor samples of the control period that ended at ``t``.

    What the simulator sends on ``Keys.state`` (and ``Keys.telemetry``)
    instead of a ``StateMsg`` when it simulates sensors: one message per
    control period, so sensors cost no extra round trip. ``meas`` is the
    block of :mod:`controller.model.measurements` (IMU samples taken during
    the period, the latest GPS, barometer and magnetometer samples with their
    own times and *new* flags). ``x`` is the true state, for logging and
    the truth estimator; an estimator flying on the sensors does not read it.
    The head is a ``StateMsg``'s; the tail the block (:class:`_Measurements`).
    """

    seq: Annotated[int, U64("step")]
    t: Annotated[float, Float("s")]  # simulated
    x: Annotated[np.ndarray, Vector(16, _STATE_UNITS)]  # as StateMsg
    on_ground: Annotated[bool, Bool()]
    t_next: Annotated[float, Float("s", allow="nan")]
    meas: Annotated[np.ndarray, _Measurements()]  # (MEAS_SIZE,), controller.model.measurements


assert SensedStateMsg.BODY.format == STATE_BODY.format  # a SensedStateMsg starts as a StateMsg
_SENSED_HEAD = SensedStateMsg._HEAD
_SENSED_BASE = _HEADER.size + STATE_BODY.size


def encode_sensed_state(seq: int, t: float, x: np.ndarray, on_ground: bool, t_next: float,
                        meas: np.ndarray) -> bytes:
    """The payload of a :class:`SensedStateMsg` (hot path: one pack per part)."""
    n = int(meas[_m.M_N_IMU])
    g = _m.M_GPS
    return b"".join((
        _SENSED_HEAD,
        STATE_BODY.pack(seq, t, *x.tolist(), on_ground, t_next),
        _SENSOR_HEAD.pack(n, int(meas[_m.M_FLAGS]), int(meas[g + _m.G_FIX]), int(meas[g + _m.G_SATS])),
        meas[_m.M_IMU:_m.M_IMU + _m.IMU_STRIDE * n].tobytes(),
        meas[g:g + 11].tobytes(),
        meas[_m.M_BARO:_m.M_MAG + _m.MAG_SIZE].tobytes(),
    ))


def decode_sensed_into(buf, meas: np.ndarray) -> tuple:
    """Check a :class:`SensedStateMsg` payload and fill ``meas`` (float64, MEAS_SIZE) from it (hot path).

    Returns the ``StateMsg`` body's values ``(seq, t, x0 .. x15, on_ground, t_next)``;
    raises :class:`WireError`. ``meas`` is left untouched by a payload that
    fails. The samples are checked and copied by one numba kernel
    (:func:`controller.model.measurements.fill_checked`) reading the
    payload's float64s in place.
    """
    if len(buf) < _SENSED_BASE + _SENSOR_HEAD.size or bytes(buf[:4]) != _SENSED_HEAD:
        raise WireError("SensedStateMsg: wrong header or truncated")
    vals = STATE_BODY.unpack_from(buf, _HEADER.size)
    try:  # values_finite inline (hot path)
        ok = math.isfinite(math.fsum(vals[1:18]))
    except (OverflowError, ValueError):
        ok = False
    if not ok:
        raise WireError("SensedStateMsg: non-finite or out-of-range value in the state")
    if math.isinf(vals[19]):
        raise WireError("SensedStateMsg: t_next is infinite")
    fill_measurements(buf, _SENSED_BASE, vals[1], meas, "SensedStateMsg")
    return vals


@_message(31)
@dataclass(frozen=True)
class EstimatorStatusMsg:
    """What the controller's estimator believes, for the ground (decimated like ``StatusMsg``, on ``Keys.estimate``).

    Published only when the controller flies on an estimator
    (:class:`controller.estimation.ekf.Ekf`); the MAVLink adapter turns it
    into GLOBAL_POSITION_INT, ATTITUDE (the estimate, not the truth),
    ESTIMATOR_STATUS and WIND_COV. ``since_*`` are the simulated seconds since
    each sensor was last fused (1e9: never); ratios are innovation test ratios
    as PX4's ``estimator_status`` reports them (``|innovation| / (gate sqrt(S))``,
    > 1: rejected). Deviations, ratios, ages and variances are never negative.
    """

    t: Annotated[float, Float("s")]  # simulated
    x: Annotated[np.ndarray, Vector(12, "pos m (NED), vel m/s, MRP 1, omega rad/s (body)")]
    pos_sd: Annotated[np.ndarray, Vector(3, "m", lo=0.0)]  # 1-sigma
    vel_sd: Annotated[np.ndarray, Vector(3, "m/s", lo=0.0)]
    att_sd: Annotated[np.ndarray, Vector(3, "rad", lo=0.0)]  # body axes
    gyro_bias: Annotated[np.ndarray, Vector(3, "rad/s")]
    accel_bias: Annotated[np.ndarray, Vector(3, "m/s^2")]
    baro_offset: Annotated[float, Float("m")]  # pressure altitude minus height above home
    vel_ratio: Annotated[float, Float("1", lo=0.0)]
    pos_horiz_ratio: Annotated[float, Float("1", lo=0.0)]
    pos_vert_ratio: Annotated[float, Float("1", lo=0.0)]
    hgt_ratio: Annotated[float, Float("1", lo=0.0)]
    mag_ratio: Annotated[float, Float("1", lo=0.0)]
    since_gps: Annotated[float, Float("s", lo=0.0)]
    since_baro: Annotated[float, Float("s", lo=0.0)]
    since_mag: Annotated[float, Float("s", lo=0.0)]
    wind_ned: Annotated[np.ndarray, Vector(3, "m/s")]  # read back from the ESO (vertical 0: not estimated)
    wind_var_horiz: Annotated[float, Float("m^2/s^2", lo=0.0)]  # variability of the horizontal wind estimate
    wind_horiz_accuracy: Annotated[float, Float("m/s", lo=0.0)]  # 1-sigma
    gps_glitch: Annotated[bool, Bool()] = False  # the last GPS sample failed the innovation gate
    dropped: Annotated[int, U32("samples", wrap=True)] = 0  # non-finite or out-of-order samples dropped
    gps_rejected: Annotated[int, U32("samples", wrap=True)] = 0  # GPS samples rejected by the gate
    baro_rejected: Annotated[int, U32("samples", wrap=True)] = 0
    mag_rejected: Annotated[int, U32("samples", wrap=True)] = 0


@_message(32)
@dataclass(frozen=True)
class FailureRequest:
    """Inject a failure into the simulated vehicle (MAV_CMD_INJECT_FAILURE, :mod:`sitl.sensors.failures`):
    a query on the simulator's ``Keys.sim_params``, answered with a :class:`Reply`."""

    unit: Annotated[int, U16("MAVLink FAILURE_UNIT")]
    kind: Annotated[int, U8("MAVLink FAILURE_TYPE")]
    instance: Annotated[int, U8("index: 0 all, 1 the first")] = 0


# --------------------------------------------------------------------------
# Flight logs (link -> controller on Keys.request): the MAVLink log protocol's list, bytes and erase
# --------------------------------------------------------------------------
MAX_LOG_ENTRIES = 1000  # logs one listing names at most
MAX_LOG_CHUNK = 1 << 15  # bytes one LogDataRequest may ask for (a reply must fit one zenoh batch, 64 KiB)


@_message(40)  # 40 and up: flight logs
@dataclass(frozen=True)
class LogListRequest:
    """The controller's flight logs, oldest first; answered with a :class:`LogListReply`."""


@_message(41)
@dataclass(frozen=True)
class LogListReply:
    """``entries``: (name, UTC start, size) of each log, oldest first (a log's index is its MAVLink id)."""

    result: Annotated[Result, Enum(Result)]
    entries: Annotated[tuple[tuple[str, int, int], ...],
                       Many(Group(Text(64), U32("s (UTC)"), U32("bytes")), max=MAX_LOG_ENTRIES)] = ()
    text: Annotated[str, Text(200)] = ""


@_message(42)
@dataclass(frozen=True)
class LogDataRequest:
    """``count`` bytes (at most :data:`MAX_LOG_CHUNK`) of log ``name`` from ``offset``; a :class:`LogDataReply`."""

    name: Annotated[str, Text(64)]
    offset: Annotated[int, U32("bytes")]
    count: Annotated[int, U32("bytes", hi=MAX_LOG_CHUNK)]


@_message(43)
@dataclass(frozen=True)
class LogDataReply:
    """The bytes of a :class:`LogDataRequest` from ``offset`` (fewer at the log's end, none past it)."""

    result: Annotated[Result, Enum(Result)]
    offset: Annotated[int, U32("bytes")] = 0
    data: Annotated[bytes, Bytes(MAX_LOG_CHUNK)] = b""
    text: Annotated[str, Text(200)] = ""


@_message(44)
@dataclass(frozen=True)
class LogEraseRequest:
    """Remove the controller's closed flight logs; answered with a :class:`Reply` (text: how many)."""


def _print_layouts() -> None:
    """Every record's layout, by type number (``python -m controller.transport.wire``)."""
    for type_id, cls in sorted(RECORDS.items()):
        print(f"{type_id:3d} {cls.__name__} (head {cls.BODY.format})")
        for name, kind, shape, unit, part in layout(cls):
            print(f"      {name:22s} {kind:44s} {shape:>4s}  {unit or '-'}  [{part}]")


if __name__ == "__main__":
    _print_layouts()
