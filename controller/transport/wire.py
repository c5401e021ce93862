"""The wire schema: every message exchanged over zenoh.

One module, imported by all three processes (simulator, controller, MAVLink
adapter). Messages are compact little-endian binary records behind a 4-byte
header ``b"VT" | version | type``. Decoding checks the header, the length and
that every float is finite; anything else raises :class:`WireError`, so a
malformed or non-finite message never reaches the plant or the control law.

Frames and units: positions and velocities in the local NED frame about home
(m, m/s); attitude as MRPs with ``R = C(sigma)^T`` body FRD to NED (see
:mod:`controller.math.mrp`); rates and torques in the body frame (rad/s, N m);
thrust along ``-z_body`` (N); time in simulated seconds.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from controller.model.enums import Command, ItemKind, Mode, Result, Severity, SimState, StatusFlag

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


class WireError(ValueError):
    """A payload that is not a valid message of this schema."""


# --------------------------------------------------------------------------
# Encoding helpers
# --------------------------------------------------------------------------
def _check_finite(values, what: str) -> None:
    # A NaN or inf anywhere makes the sum non-finite; one C-level pass.
    try:
        ok = math.isfinite(math.fsum(values))
    except (OverflowError, ValueError):  # fsum raises on inf - inf and on an overflow near 1e308
        ok = False
    if not ok:
        raise WireError(f"{what}: non-finite or out-of-range value")


def _text(s: str, limit: int) -> bytes:
    b = s.encode("utf-8")[:limit]
    return struct.pack("<H", len(b)) + b


def _read_text(buf: bytes, off: int, what: str) -> tuple[str, int]:
    if off + 2 > len(buf):
        raise WireError(f"{what}: truncated text")
    (n,) = struct.unpack_from("<H", buf, off)
    off += 2
    if off + n > len(buf):
        raise WireError(f"{what}: truncated text")
    try:
        return bytes(buf[off : off + n]).decode("utf-8"), off + n
    except UnicodeDecodeError as exc:
        raise WireError(f"{what}: text is not utf-8") from exc


_REGISTRY: dict[int, type] = {}


def _message(type_id: int):
    def register(cls):
        if type_id in _REGISTRY:  # two messages with one number: a merge that went wrong
            raise ValueError(f"message type {type_id} is both {_REGISTRY[type_id].__name__} and {cls.__name__}")
        cls.TYPE = type_id
        cls._HEAD = _HEADER.pack(MAGIC, VERSION, type_id)
        _REGISTRY[type_id] = cls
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
        name = _REGISTRY[type_id].__name__ if type_id in _REGISTRY else f"type {type_id}"
        raise WireError(f"expected {cls.__name__}, got {name}")
    return memoryview(buf)[_HEADER.size :]


def decode(buf):
    """Decode any message by its header's type."""
    if len(buf) < _HEADER.size:
        raise WireError("payload shorter than the header")
    type_id = buf[3]
    cls = _REGISTRY.get(type_id)
    if cls is None:
        raise WireError(f"unknown message type {type_id}")
    return cls.decode(buf)


# --------------------------------------------------------------------------
# Lockstep messages (hot path)
# --------------------------------------------------------------------------
_STATE = struct.Struct("<Qd16dBd")
_COMMAND = struct.Struct("<Qd4d")
STATE_BODY = _STATE  # the bodies after the 4-byte header, for hot-path decoders
COMMAND_BODY = _COMMAND


@_message(1)
@dataclass(frozen=True)
class StateMsg:
    """Plant state for step ``seq``, published by the simulator each control period.

    ``t_next`` announces when the next state is taken (the end of this control
    period), so a controller can sample its reference for it while it waits;
    nan when the sender does not say.
    """

    seq: int
    t: float  # s, simulated
    x: np.ndarray  # (16,), layout POS, VEL, SIGMA, OMEGA, THRUST, TORQUE
    on_ground: bool = False
    t_next: float = math.nan  # s, simulated time of state seq + 1; nan: not announced

    def encode(self) -> bytes:
        return encode_state(self.seq, self.t, self.x, self.on_ground, self.t_next)

    @classmethod
    def decode(cls, buf) -> "StateMsg":
        body = _body(buf, cls)
        if len(body) != _STATE.size:
            raise WireError(f"StateMsg: body is {len(body)} bytes, expected {_STATE.size}")
        vals = _STATE.unpack(body)
        _check_finite(vals[1:18], "StateMsg")
        t_next = vals[19]
        if math.isinf(t_next):
            raise WireError("StateMsg: t_next is infinite")
        return cls(vals[0], vals[1], np.array(vals[2:18]), bool(vals[18]), t_next)


def encode_state(seq: int, t: float, x: np.ndarray, on_ground: bool, t_next: float = math.nan) -> bytes:
    return StateMsg._HEAD + _STATE.pack(seq, t, *x.tolist(), on_ground, t_next)


@_message(2)
@dataclass(frozen=True)
class CommandMsg:
    """Actuator setpoint for step ``seq``: the controller's reply to ``StateMsg(seq)``."""

    seq: int
    t: float  # s, simulated time of the state it answers
    thrust: float  # T_d, N
    torque_body: tuple[float, float, float]  # tau_d, N m

    def encode(self) -> bytes:
        return self._HEAD + _COMMAND.pack(self.seq, self.t, self.thrust, *self.torque_body)

    @classmethod
    def decode(cls, buf) -> "CommandMsg":
        body = _body(buf, cls)
        if len(body) != _COMMAND.size:
            raise WireError(f"CommandMsg: body is {len(body)} bytes, expected {_COMMAND.size}")
        vals = _COMMAND.unpack(body)
        _check_finite(vals[1:], "CommandMsg")
        return cls(vals[0], vals[1], vals[2], (vals[3], vals[4], vals[5]))


# --------------------------------------------------------------------------
# Controller status (to the ground)
# --------------------------------------------------------------------------
_STATUS = struct.Struct("<QdBBIii" + "d" * 39 + "H")
_STATUS_FLAGS = sum(int(f) for f in StatusFlag)


@_message(3)
@dataclass(frozen=True)
class StatusMsg:
    """What the controller is doing, for telemetry (decimated, not lockstep)."""

    seq: int
    t: float  # s
    mode: Mode
    armed: bool
    mission_id: int  # id of the mission the controller holds (0: none)
    mission_current: int  # index of the item being flown, -1 none
    mission_reached: int  # last item index reached, -1 none
    reference: np.ndarray  # (18,), REF_* layout
    dist_accel_ned: np.ndarray  # (3,) ESO estimate of the compound translational disturbance, m/s^2
    dist_rot: np.ndarray  # (3,) ESO estimate of the rotational compound disturbance, rad/s^2
    thrust_d: float  # N
    torque_d_body: np.ndarray  # (3,) N m
    target_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m: where a go-to, return or orbit goes
    orbit_radius: float = 0.0  # m, > 0 clockwise; 0: not orbiting
    sigma_d: np.ndarray = field(default_factory=lambda: np.zeros(3))  # desired attitude (MRP) of the last step
    omega_d_body: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rad/s, desired body rate
    flags: StatusFlag = StatusFlag(0)
    thrust_norm: float = 0.0  # thrust_d as PX4 normalises it: MPC_THR_HOVER at the nominal hover, in [0, 1]

    def encode(self) -> bytes:
        return self._HEAD + _STATUS.pack(
            self.seq,
            self.t,
            int(self.mode),
            bool(self.armed),
            self.mission_id,
            self.mission_current,
            self.mission_reached,
            *np.asarray(self.reference, dtype=float).tolist(),
            *np.asarray(self.dist_accel_ned, dtype=float).tolist(),
            *np.asarray(self.dist_rot, dtype=float).tolist(),
            self.thrust_d,
            *np.asarray(self.torque_d_body, dtype=float).tolist(),
            *np.asarray(self.target_ned, dtype=float).tolist(),
            self.orbit_radius,
            *np.asarray(self.sigma_d, dtype=float).tolist(),
            *np.asarray(self.omega_d_body, dtype=float).tolist(),
            self.thrust_norm,
            int(self.flags) & 0xFFFF,
        )

    @classmethod
    def decode(cls, buf) -> "StatusMsg":
        body = _body(buf, cls)
        if len(body) != _STATUS.size:
            raise WireError(f"StatusMsg: body is {len(body)} bytes, expected {_STATUS.size}")
        v = _STATUS.unpack(body)
        _check_finite(v[7:46], "StatusMsg")
        if v[46] & ~_STATUS_FLAGS:
            raise WireError(f"StatusMsg: unknown flags {v[46]:#x}")
        try:
            mode = Mode(v[2])
        except ValueError as exc:
            raise WireError(f"StatusMsg: unknown mode {v[2]}") from exc
        return cls(
            v[0], v[1], mode, bool(v[3]), v[4], v[5], v[6],
            np.array(v[7:25]), np.array(v[25:28]), np.array(v[28:31]), v[31], np.array(v[32:35]),
            np.array(v[35:38]), v[38], np.array(v[39:42]), np.array(v[42:45]), StatusFlag(v[46]), v[45],
        )


_SIMSTATUS = struct.Struct("<QdBdd")


@_message(4)
@dataclass(frozen=True)
class SimStatusMsg:
    """The simulator's clock and health, about twice a second of wall time."""

    seq: int
    t: float  # s, simulated
    state: SimState
    speed: float  # requested pacing (0 = as fast as lockstep allows)
    realtime_factor: float  # simulated s per wall s, measured

    def encode(self) -> bytes:
        return self._HEAD + _SIMSTATUS.pack(
            self.seq, self.t, int(self.state), self.speed, self.realtime_factor
        )

    @classmethod
    def decode(cls, buf) -> "SimStatusMsg":
        body = _body(buf, cls)
        if len(body) != _SIMSTATUS.size:
            raise WireError("SimStatusMsg: wrong length")
        v = _SIMSTATUS.unpack(body)
        _check_finite(v[1:2] + v[3:], "SimStatusMsg")
        try:
            state = SimState(v[2])
        except ValueError as exc:
            raise WireError(f"SimStatusMsg: unknown state {v[2]}") from exc
        return cls(v[0], v[1], state, v[3], v[4])


@_message(5)
@dataclass(frozen=True)
class EventMsg:
    """A line for the ground station (STATUSTEXT): mode changes, faults."""

    severity: Severity
    source: str  # "sim", "controller", "link"
    text: str

    def encode(self) -> bytes:
        return self._HEAD + struct.pack("<B", int(self.severity)) + _text(self.source, 32) + _text(
            self.text, 200
        )

    @classmethod
    def decode(cls, buf) -> "EventMsg":
        body = bytes(_body(buf, cls))
        if len(body) < 1:
            raise WireError("EventMsg: empty body")
        try:
            sev = Severity(body[0])
        except ValueError as exc:
            raise WireError(f"EventMsg: unknown severity {body[0]}") from exc
        source, off = _read_text(body, 1, "EventMsg")
        text, off = _read_text(body, off, "EventMsg")
        if off != len(body):
            raise WireError("EventMsg: trailing bytes")
        return cls(sev, source, text)


# --------------------------------------------------------------------------
# Requests to the controller (zenoh queries on Keys.request) and replies
# --------------------------------------------------------------------------
_CMD = struct.Struct("<BB7d")


def _check_finite_or_nan(values, what: str) -> None:
    """NaN is allowed ("unset"); an infinity is not."""
    for v in values:
        if math.isinf(v):
            raise WireError(f"{what}: infinite value")


@_message(10)
@dataclass(frozen=True)
class CommandRequest:
    """A vehicle command (:class:`~controller.model.enums.Command` says what ``p1`` .. ``p7`` are);
    answered with a :class:`Reply`. NaN parameters are unset; infinities are refused."""

    command: Command
    force: bool = False
    p1: float = 0.0
    p2: float = 0.0
    p3: float = 0.0
    p4: float = 0.0
    p5: float = 0.0
    p6: float = 0.0
    p7: float = 0.0

    @property
    def params(self) -> tuple[float, ...]:
        return (self.p1, self.p2, self.p3, self.p4, self.p5, self.p6, self.p7)

    def encode(self) -> bytes:
        return self._HEAD + _CMD.pack(int(self.command), bool(self.force), *self.params)

    @classmethod
    def decode(cls, buf) -> "CommandRequest":
        body = _body(buf, cls)
        if len(body) != _CMD.size:
            raise WireError("CommandRequest: wrong length")
        v = _CMD.unpack(body)
        _check_finite_or_nan(v[2:], "CommandRequest")
        try:
            cmd = Command(v[0])
        except ValueError as exc:
            raise WireError(f"CommandRequest: unknown command {v[0]}") from exc
        return cls(cmd, bool(v[1]), *v[2:9])


_ITEM = struct.Struct("<BH6d")
MAX_MISSION_ITEMS = 500


@dataclass(frozen=True)
class MissionItem:
    """One mission item, already converted to local NED about home."""

    kind: ItemKind
    seq: int  # the MAVLink sequence number it came from (for MISSION_ITEM_REACHED)
    pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m
    param: float = 0.0  # LOITER_TIME, DELAY: s; CHANGE_SPEED: m/s; LOITER_TURNS: turns; JUMP: repeats
    yaw: float = 0.0  # rad (used only when has_yaw)
    has_yaw: bool = False
    param2: float = 0.0  # LOITER_TURNS: radius, m (> 0 clockwise); JUMP: the index jumped to


@_message(11)
@dataclass(frozen=True)
class MissionRequest:
    """Replace the controller's mission, whole; answered with a :class:`Reply`."""

    mission_id: int
    items: tuple[MissionItem, ...] = field(default_factory=tuple)
    cruise_speed: float = 2.0  # m/s, until a CHANGE_SPEED item says otherwise

    def encode(self) -> bytes:
        if len(self.items) > MAX_MISSION_ITEMS:
            raise WireError(f"MissionRequest: {len(self.items)} items, at most {MAX_MISSION_ITEMS}")
        parts = [self._HEAD, struct.pack("<IdH", self.mission_id, self.cruise_speed, len(self.items))]
        for it in self.items:
            parts.append(
                _ITEM.pack(int(it.kind), it.seq, *it.pos_ned, it.param, it.yaw if it.has_yaw else math.nan,
                           it.param2)
            )
        return b"".join(parts)

    @classmethod
    def decode(cls, buf) -> "MissionRequest":
        body = _body(buf, cls)
        head = struct.Struct("<IdH")
        if len(body) < head.size:
            raise WireError("MissionRequest: truncated")
        mission_id, speed, n = head.unpack_from(body, 0)
        if n > MAX_MISSION_ITEMS:
            raise WireError(f"MissionRequest: {n} items, at most {MAX_MISSION_ITEMS}")
        if len(body) != head.size + n * _ITEM.size:
            raise WireError("MissionRequest: length does not match the item count")
        _check_finite([speed], "MissionRequest")
        items = []
        for i in range(n):
            v = _ITEM.unpack_from(body, head.size + i * _ITEM.size)
            _check_finite(v[2:6] + v[7:8], f"MissionRequest item {i}")
            try:
                kind = ItemKind(v[0])
            except ValueError as exc:
                raise WireError(f"MissionRequest item {i}: unknown kind {v[0]}") from exc
            has_yaw = not math.isnan(v[6])
            if has_yaw and not math.isfinite(v[6]):
                raise WireError(f"MissionRequest item {i}: non-finite yaw")
            items.append(MissionItem(kind, v[1], (v[2], v[3], v[4]), v[5], v[6] if has_yaw else 0.0, has_yaw, v[7]))
        return cls(mission_id, tuple(items), speed)


class ParamOp(enum.IntEnum):
    LIST = 1
    GET = 2
    SET = 3


@_message(12)
@dataclass(frozen=True)
class ParamRequest:
    """Read or write the controller's parameters; answered with a :class:`ParamReply`."""

    op: ParamOp
    name: str = ""  # at most 16 characters (MAVLink param_id)
    value: float = 0.0

    def encode(self) -> bytes:
        return self._HEAD + struct.pack("<Bd", int(self.op), self.value) + _text(self.name, 16)

    @classmethod
    def decode(cls, buf) -> "ParamRequest":
        body = bytes(_body(buf, cls))
        if len(body) < 9:
            raise WireError("ParamRequest: truncated")
        op, value = struct.unpack_from("<Bd", body, 0)
        try:
            op = ParamOp(op)
        except ValueError as exc:
            raise WireError(f"ParamRequest: unknown op {op}") from exc
        name, off = _read_text(body, 9, "ParamRequest")
        if off != len(body):
            raise WireError("ParamRequest: trailing bytes")
        if op == ParamOp.SET:
            _check_finite([value], "ParamRequest")
        return cls(op, name, value)


@_message(13)
@dataclass(frozen=True)
class ParamReply:
    """Result of a :class:`ParamRequest` and the parameters it concerns, in table order."""

    result: Result
    params: tuple[tuple[str, float], ...] = ()
    text: str = ""

    def encode(self) -> bytes:
        parts = [self._HEAD, struct.pack("<BH", int(self.result), len(self.params))]
        for name, value in self.params:
            parts.append(_text(name, 16) + struct.pack("<d", value))
        parts.append(_text(self.text, 200))
        return b"".join(parts)

    @classmethod
    def decode(cls, buf) -> "ParamReply":
        body = bytes(_body(buf, cls))
        if len(body) < 3:
            raise WireError("ParamReply: truncated")
        result, n = struct.unpack_from("<BH", body, 0)
        off = 3
        params = []
        for _ in range(n):
            name, off = _read_text(body, off, "ParamReply")
            if off + 8 > len(body):
                raise WireError("ParamReply: truncated")
            (value,) = struct.unpack_from("<d", body, off)
            off += 8
            params.append((name, value))
        text, off = _read_text(body, off, "ParamReply")
        try:
            result = Result(result)
        except ValueError as exc:
            raise WireError(f"ParamReply: unknown result {result}") from exc
        return cls(result, tuple(params), text)


@_message(14)
@dataclass(frozen=True)
class Reply:
    """Result of a :class:`CommandRequest` or :class:`MissionRequest`."""

    result: Result
    text: str = ""

    def encode(self) -> bytes:
        return self._HEAD + struct.pack("<B", int(self.result)) + _text(self.text, 200)

    @classmethod
    def decode(cls, buf) -> "Reply":
        body = bytes(_body(buf, cls))
        if len(body) < 1:
            raise WireError("Reply: truncated")
        try:
            result = Result(body[0])
        except ValueError as exc:
            raise WireError(f"Reply: unknown result {body[0]}") from exc
        text, off = _read_text(body, 1, "Reply")
        if off != len(body):
            raise WireError("Reply: trailing bytes")
        return cls(result, text)


# --------------------------------------------------------------------------
# Streams from the ground (link -> controller, on Keys.setpoint)
# --------------------------------------------------------------------------
_MANUAL = struct.Struct("<4dH")


@_message(15)
@dataclass(frozen=True)
class ManualControlMsg:
    """A ground station's sticks (MAVLink MANUAL_CONTROL), each normalised to [-1, 1].

    ``x`` forward (pitch stick), ``y`` right (roll stick), ``z`` up (throttle
    stick, 0 centred), ``r`` turn right (yaw stick), ``buttons`` as sent.
    """

    x: float
    y: float
    z: float
    r: float
    buttons: int = 0

    def encode(self) -> bytes:
        return self._HEAD + _MANUAL.pack(self.x, self.y, self.z, self.r, self.buttons & 0xFFFF)

    @classmethod
    def decode(cls, buf) -> "ManualControlMsg":
        body = _body(buf, cls)
        if len(body) != _MANUAL.size:
            raise WireError("ManualControlMsg: wrong length")
        v = _MANUAL.unpack(body)
        _check_finite(v[:4], "ManualControlMsg")
        if any(abs(a) > 1.0 for a in v[:4]):
            raise WireError("ManualControlMsg: a stick outside [-1, 1]")
        return cls(*v)


_OFFBOARD = struct.Struct("<11d")


@_message(17)
@dataclass(frozen=True)
class OffboardSetpointMsg:
    """An offboard setpoint, NED about home (the link has resolved the frame and checked the type mask).

    Each of ``pos_ned``, ``vel_ned``, ``acc_ned`` (per axis), ``yaw`` and
    ``yaw_rate`` is NaN when not given; infinities are refused.
    """

    pos_ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # m
    vel_ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # m/s
    acc_ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # m/s^2
    yaw: float = math.nan  # rad
    yaw_rate: float = math.nan  # rad/s

    def encode(self) -> bytes:
        return self._HEAD + _OFFBOARD.pack(*self.pos_ned, *self.vel_ned, *self.acc_ned, self.yaw, self.yaw_rate)

    @classmethod
    def decode(cls, buf) -> "OffboardSetpointMsg":
        body = _body(buf, cls)
        if len(body) != _OFFBOARD.size:
            raise WireError("OffboardSetpointMsg: wrong length")
        v = _OFFBOARD.unpack(body)
        _check_finite_or_nan(v, "OffboardSetpointMsg")
        return cls(v[0:3], v[3:6], v[6:9], v[9], v[10])


_ATTITUDE = struct.Struct("<7d")


@_message(18)
@dataclass(frozen=True)
class AttitudeSetpointMsg:
    """An offboard attitude setpoint: the MRP of ``R_d`` (NaN: rates only), body rates (rad/s, NaN: not
    given) and the collective thrust, normalised to [0, 1] as PX4 takes it."""

    sigma: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    rates_body: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    thrust: float = 0.0

    def encode(self) -> bytes:
        return self._HEAD + _ATTITUDE.pack(*self.sigma, *self.rates_body, self.thrust)

    @classmethod
    def decode(cls, buf) -> "AttitudeSetpointMsg":
        body = _body(buf, cls)
        if len(body) != _ATTITUDE.size:
            raise WireError("AttitudeSetpointMsg: wrong length")
        v = _ATTITUDE.unpack(body)
        _check_finite_or_nan(v, "AttitudeSetpointMsg")
        if not 0.0 <= v[6] <= 1.0:
            raise WireError("AttitudeSetpointMsg: thrust outside [0, 1]")
        if any(math.isnan(a) for a in v[0:3]) and any(math.isnan(a) for a in v[3:6]):
            raise WireError("AttitudeSetpointMsg: neither an attitude nor body rates")
        return cls(v[0:3], v[3:6], v[6])


_BATTERY = struct.Struct("<6d")


@_message(19)
@dataclass(frozen=True)
class BatteryMsg:
    """The simulated pack (sim -> controller, link), every 0.1 s of simulated time."""

    t: float  # s, simulated
    voltage_v: float  # V, terminal
    current_a: float  # A, drawn
    remaining: float  # state of charge, 0..1
    used_mah: float  # mAh since the start
    cells: float  # in series

    def encode(self) -> bytes:
        return self._HEAD + _BATTERY.pack(self.t, self.voltage_v, self.current_a, self.remaining, self.used_mah,
                                          self.cells)

    @classmethod
    def decode(cls, buf) -> "BatteryMsg":
        body = _body(buf, cls)
        if len(body) != _BATTERY.size:
            raise WireError("BatteryMsg: wrong length")
        v = _BATTERY.unpack(body)
        _check_finite(v, "BatteryMsg")
        if not 0.0 <= v[3] <= 1.0 or v[1] < 0.0 or v[5] < 1.0:
            raise WireError("BatteryMsg: remaining outside [0, 1], negative voltage or no cell")
        return cls(*v)


@_message(20)
@dataclass(frozen=True)
class GroundLinkMsg:
    """The link heard a ground station's HEARTBEAT (link -> controller, on Keys.setpoint): the data link lives."""

    sysid: int = 255

    def encode(self) -> bytes:
        return self._HEAD + struct.pack("<B", self.sysid & 0xFF)

    @classmethod
    def decode(cls, buf) -> "GroundLinkMsg":
        body = _body(buf, cls)
        if len(body) != 1:
            raise WireError("GroundLinkMsg: wrong length")
        return cls(body[0])


MAX_FENCE_VERTICES = 500
_FENCE_HEAD = struct.Struct("<H3d")
_ZONE = struct.Struct("<BBHd")  # shape (0 polygon, 1 circle), inclusion, vertices, radius


@_message(21)
@dataclass(frozen=True)
class FenceRequest:
    """Replace the geofence whole (NED about home, m); answered with a :class:`Reply`.

    ``zones``: ``(inclusion, vertices_ne, radius)``: a polygon (``radius`` 0,
    three or more vertices) or a circle (one vertex, the centre, and its
    ``radius`` > 0). ``return_ned``: the fence's return point (NaN: none).
    """

    zones: tuple[tuple[bool, tuple[tuple[float, float], ...], float], ...] = ()
    return_ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)

    def encode(self) -> bytes:
        n = sum(len(z[1]) for z in self.zones)
        if n > MAX_FENCE_VERTICES:
            raise WireError(f"FenceRequest: {n} vertices, at most {MAX_FENCE_VERTICES}")
        parts = [self._HEAD, _FENCE_HEAD.pack(len(self.zones), *self.return_ned)]
        for inclusion, vertices, radius in self.zones:
            parts.append(_ZONE.pack(1 if radius > 0 else 0, bool(inclusion), len(vertices), radius))
            parts.extend(struct.pack("<2d", *v) for v in vertices)
        return b"".join(parts)

    @classmethod
    def decode(cls, buf) -> "FenceRequest":
        body = bytes(_body(buf, cls))
        if len(body) < _FENCE_HEAD.size:
            raise WireError("FenceRequest: truncated")
        n_zones, *ret = _FENCE_HEAD.unpack_from(body, 0)
        _check_finite_or_nan(ret, "FenceRequest")
        off, zones, total = _FENCE_HEAD.size, [], 0
        for _ in range(n_zones):
            if off + _ZONE.size > len(body):
                raise WireError("FenceRequest: truncated zone")
            shape, inclusion, nv, radius = _ZONE.unpack_from(body, off)
            off += _ZONE.size
            total += nv
            if total > MAX_FENCE_VERTICES or off + 16 * nv > len(body):
                raise WireError("FenceRequest: too many or truncated vertices")
            vertices = tuple(struct.unpack_from("<2d", body, off + 16 * k) for k in range(nv))
            off += 16 * nv
            _check_finite([radius] + [c for v in vertices for c in v], "FenceRequest")
            zones.append((bool(inclusion), vertices, radius if shape == 1 else 0.0))
        if off != len(body):
            raise WireError("FenceRequest: trailing bytes")
        return cls(tuple(zones), tuple(ret))


MAX_RALLY_POINTS = 50
_POINT = struct.Struct("<3d")


@_message(16)
@dataclass(frozen=True)
class RallyRequest:
    """Replace the rally points (NED about home, m) whole; answered with a :class:`Reply`."""

    points: tuple[tuple[float, float, float], ...] = ()

    def encode(self) -> bytes:
        if len(self.points) > MAX_RALLY_POINTS:
            raise WireError(f"RallyRequest: {len(self.points)} points, at most {MAX_RALLY_POINTS}")
        return self._HEAD + struct.pack("<H", len(self.points)) + b"".join(_POINT.pack(*p) for p in self.points)

    @classmethod
    def decode(cls, buf) -> "RallyRequest":
        body = _body(buf, cls)
        if len(body) < 2:
            raise WireError("RallyRequest: truncated")
        (n,) = struct.unpack_from("<H", body, 0)
        if n > MAX_RALLY_POINTS:
            raise WireError(f"RallyRequest: {n} points, at most {MAX_RALLY_POINTS}")
        if len(body) != 2 + n * _POINT.size:
            raise WireError("RallyRequest: length does not match the point count")
        points = tuple(_POINT.unpack_from(body, 2 + i * _POINT.size) for i in range(n))
        _check_finite([v for p in points for v in p], "RallyRequest")
        return cls(points)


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


_CLOCK = struct.Struct("<BQd")


@_message(22)
@dataclass(frozen=True)
class ClockRequest:
    """Control the simulator's clock (lockstep gate); answered with a :class:`ClockReply`.

    ``speed``: the pacing from now on (0: as fast as lockstep allows, 1: wall
    clock), NaN: unchanged. ``steps`` is used by RUN and RUN_TO only.
    """

    op: ClockOp
    steps: int = 0  # control periods to integrate (RUN), or the step to stand at (RUN_TO)
    speed: float = math.nan

    def encode(self) -> bytes:
        return self._HEAD + _CLOCK.pack(int(self.op), int(self.steps), self.speed)

    @classmethod
    def decode(cls, buf) -> "ClockRequest":
        body = _body(buf, cls)
        if len(body) != _CLOCK.size:
            raise WireError("ClockRequest: wrong length")
        op, steps, speed = _CLOCK.unpack(body)
        try:
            op = ClockOp(op)
        except ValueError as exc:
            raise WireError(f"ClockRequest: unknown op {op}") from exc
        if not math.isnan(speed) and not (math.isfinite(speed) and speed >= 0.0):
            raise WireError("ClockRequest: speed must be >= 0 (or NaN: unchanged)")
        if steps > 2**40:
            raise WireError(f"ClockRequest: {steps} steps is more than any run")
        return cls(op, steps, speed)


_CLOCKREPLY = struct.Struct("<BQdB16dB")


@_message(23)
@dataclass(frozen=True)
class ClockReply:
    """Where the simulator's clock stands: step ``seq`` at ``t``, the true state ``x`` of that step.

    ``paused``: the clock stands still at ``seq`` (state ``seq`` was answered
    by the controller and is not integrated yet); otherwise it runs and
    ``seq``, ``t``, ``x`` are a snapshot. ``result`` is not ACCEPTED when the
    request was refused or cut short (the simulator stopped), ``text`` says why.
    """

    result: Result
    seq: int
    t: float  # s, simulated
    paused: bool
    x: np.ndarray  # (16,), layout POS, VEL, SIGMA, OMEGA, THRUST, TORQUE
    on_ground: bool = False
    text: str = ""

    def encode(self) -> bytes:
        return self._HEAD + _CLOCKREPLY.pack(int(self.result), self.seq, self.t, bool(self.paused),
                                             *np.asarray(self.x, dtype=float).tolist(),
                                             bool(self.on_ground)) + _text(self.text, 200)

    @classmethod
    def decode(cls, buf) -> "ClockReply":
        body = bytes(_body(buf, cls))
        if len(body) < _CLOCKREPLY.size:
            raise WireError("ClockReply: truncated")
        v = _CLOCKREPLY.unpack_from(body, 0)
        _check_finite(v[2:3] + v[4:20], "ClockReply")
        try:
            result = Result(v[0])
        except ValueError as exc:
            raise WireError(f"ClockReply: unknown result {v[0]}") from exc
        text, off = _read_text(body, _CLOCKREPLY.size, "ClockReply")
        if off != len(body):
            raise WireError("ClockReply: trailing bytes")
        return cls(result, v[1], v[2], bool(v[3]), np.array(v[4:20]), bool(v[20]), text)


class _EmptyBody:
    """A request that is its header alone."""

    def encode(self) -> bytes:
        return self._HEAD

    @classmethod
    def decode(cls, buf):
        if len(_body(buf, cls)) != 0:
            raise WireError(f"{cls.__name__}: trailing bytes")
        return cls()


@_message(24)
@dataclass(frozen=True)
class StatusRequest(_EmptyBody):
    """Ask the controller for its :class:`StatusMsg` now (on ``Keys.request``): exact at a standing clock."""


@_message(25)
@dataclass(frozen=True)
class FlushRequest(_EmptyBody):
    """Write the full-rate record so far to disk (controller on ``Keys.request``, simulator on ``Keys.clock``);
    answered with a :class:`Reply` whose text is the number of rows written."""


# --------------------------------------------------------------------------
# Sensors on the lockstep (issue 14): the state and the period's sensor samples in one message
# --------------------------------------------------------------------------
from controller.model import measurements as _m  # noqa: E402  (kept with the messages that use it)

_SENSOR_HEAD = struct.Struct("<4B3x")  # IMU samples, flags, GPS fix type, GPS satellites; the doubles 8-aligned
_SENSED_BASE = _HEADER.size + _STATE.size + _SENSOR_HEAD.size
_FLAG_BITS = 127
_MAX_FIX = 8  # MAVLink GPS_FIX_TYPE: 0 .. 8


@_message(30)  # 30 and up: sensors and estimation (issue 14)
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

    Body after the header: the ``StateMsg`` body, 4 bytes (IMU sample count,
    flags, GPS fix type, satellites) and 3 of padding, then float64: ``7 n`` IMU values, GPS
    (t, pos 3, vel 3, eph, epv, hdop, vdop), baro (t, Pa, deg C), mag (t,
    3 gauss). Decoding checks the length against the count, that every float
    is finite, the counts and enums in range, every sample no later than
    ``t`` and IMU times in order, accuracies not negative and, with a
    barometer, a positive pressure.
    """

    seq: int
    t: float  # s, simulated
    x: np.ndarray  # (16,), as StateMsg
    on_ground: bool
    t_next: float
    meas: np.ndarray  # (MEAS_SIZE,), controller.model.measurements

    def encode(self) -> bytes:
        return encode_sensed_state(self.seq, self.t, self.x, self.on_ground, self.t_next, self.meas)

    @classmethod
    def decode(cls, buf) -> "SensedStateMsg":
        _body(buf, cls)
        meas = _m.empty_measurements()
        v = decode_sensed_into(buf, meas)
        return cls(v[0], v[1], np.array(v[2:18]), bool(v[18]), v[19], meas)


def encode_sensed_state(seq: int, t: float, x: np.ndarray, on_ground: bool, t_next: float,
                        meas: np.ndarray) -> bytes:
    """The payload of a :class:`SensedStateMsg` (hot path: one pack per part)."""
    n = int(meas[_m.M_N_IMU])
    g = _m.M_GPS
    return b"".join((
        SensedStateMsg._HEAD,
        _STATE.pack(seq, t, *x.tolist(), on_ground, t_next),
        _SENSOR_HEAD.pack(n, int(meas[_m.M_FLAGS]), int(meas[g + _m.G_FIX]), int(meas[g + _m.G_SATS])),
        meas[_m.M_IMU:_m.M_IMU + _m.IMU_STRIDE * n].tobytes(),
        meas[g:g + 11].tobytes(),
        meas[_m.M_BARO:_m.M_MAG + _m.MAG_SIZE].tobytes(),
    ))


def decode_sensed_into(buf, meas: np.ndarray) -> tuple:
    """Check a :class:`SensedStateMsg` payload and fill ``meas`` (float64, MEAS_SIZE) from it.

    Returns the ``StateMsg`` body's values ``(seq, t, x0 .. x15, on_ground, t_next)``;
    raises :class:`WireError`. ``meas`` is left untouched by a payload that
    fails. The samples are checked and copied by one numba kernel
    (:func:`controller.model.measurements.fill_checked`) reading the
    payload's float64s in place.
    """
    if len(buf) < _SENSED_BASE or bytes(buf[:4]) != SensedStateMsg._HEAD:
        raise WireError("SensedStateMsg: wrong header or truncated")
    n, flags, fix, sats = _SENSOR_HEAD.unpack_from(buf, _SENSED_BASE - _SENSOR_HEAD.size)
    if n > _m.MAX_IMU:
        raise WireError(f"SensedStateMsg: {n} IMU samples, at most {_m.MAX_IMU}")
    count = _m.IMU_STRIDE * n + _m.WIRE_DOUBLES_FIXED
    if len(buf) != _SENSED_BASE + 8 * count:
        raise WireError(f"SensedStateMsg: {len(buf)} bytes for {n} IMU samples, expected {_SENSED_BASE + 8 * count}")
    if flags > _FLAG_BITS or fix > _MAX_FIX:
        raise WireError(f"SensedStateMsg: flags {flags} or GPS fix type {fix} out of range")
    vals = _STATE.unpack_from(buf, _HEADER.size)
    try:
        ok = math.isfinite(math.fsum(vals[1:18]))
    except (OverflowError, ValueError):
        ok = False
    if not ok:
        raise WireError("SensedStateMsg: non-finite or out-of-range value in the state")
    if math.isinf(vals[19]):
        raise WireError("SensedStateMsg: t_next is infinite")
    err = _m.fill_checked(np.frombuffer(buf, "<f8", count, _SENSED_BASE), n, flags, fix, sats, vals[1], meas)
    if err:
        raise WireError(f"SensedStateMsg: {_m.FILL_ERRORS[err]}")
    return vals


_ESTIMATOR = struct.Struct("<d12d3d3d3d3d3dd5d3d3d2dB4I")


def _unpack_fixed(buf, cls, st: struct.Struct) -> tuple:
    """The values of a fixed-size record of type ``cls`` laid out as ``st`` (header and length checked)."""
    body = _body(buf, cls)
    if len(body) != st.size:
        raise WireError(f"{cls.__name__}: body is {len(body)} bytes, expected {st.size}")
    return st.unpack(body)


@_message(31)
@dataclass(frozen=True)
class EstimatorStatusMsg:
    """What the controller's estimator believes, for the ground (decimated like ``StatusMsg``, on ``Keys.estimate``).

    Published only when the controller flies on an estimator
    (:class:`controller.estimation.ekf.Ekf`); the MAVLink adapter turns it
    into GLOBAL_POSITION_INT, ATTITUDE (the estimate, not the truth),
    ESTIMATOR_STATUS and WIND_COV. ``since_*`` are the simulated seconds since
    each sensor was last fused (1e9: never); ratios are innovation test ratios
    (``innovation^2 / (gate^2 S)``, > 1: rejected).
    """

    t: float  # s, simulated
    x: np.ndarray  # (12,) estimated pos (m, NED), vel (m/s), MRP, omega (rad/s, body)
    pos_sd: np.ndarray  # (3,) m, 1-sigma
    vel_sd: np.ndarray  # (3,) m/s
    att_sd: np.ndarray  # (3,) rad, body axes
    gyro_bias: np.ndarray  # (3,) rad/s
    accel_bias: np.ndarray  # (3,) m/s^2
    baro_offset: float  # m, pressure altitude minus height above home
    vel_ratio: float
    pos_horiz_ratio: float
    pos_vert_ratio: float
    hgt_ratio: float
    mag_ratio: float
    since_gps: float  # s
    since_baro: float  # s
    since_mag: float  # s
    wind_ned: np.ndarray  # (3,) m/s, the wind read back from the ESO (vertical 0: not estimated)
    wind_var_horiz: float  # m^2/s^2, variability of the horizontal wind estimate
    wind_horiz_accuracy: float  # m/s, 1-sigma
    gps_glitch: bool = False  # the last GPS sample failed the innovation gate
    dropped: int = 0  # non-finite or out-of-order samples dropped
    gps_rejected: int = 0  # GPS samples rejected by the gate
    baro_rejected: int = 0
    mag_rejected: int = 0

    def encode(self) -> bytes:
        f = lambda a: np.asarray(a, dtype=float).tolist()  # noqa: E731
        return self._HEAD + _ESTIMATOR.pack(
            self.t, *f(self.x), *f(self.pos_sd), *f(self.vel_sd), *f(self.att_sd), *f(self.gyro_bias),
            *f(self.accel_bias), self.baro_offset, self.vel_ratio, self.pos_horiz_ratio, self.pos_vert_ratio,
            self.hgt_ratio, self.mag_ratio, self.since_gps, self.since_baro, self.since_mag, *f(self.wind_ned),
            self.wind_var_horiz, self.wind_horiz_accuracy, bool(self.gps_glitch), self.dropped & 0xFFFFFFFF,
            self.gps_rejected & 0xFFFFFFFF, self.baro_rejected & 0xFFFFFFFF, self.mag_rejected & 0xFFFFFFFF)

    @classmethod
    def decode(cls, buf) -> "EstimatorStatusMsg":
        v = _unpack_fixed(buf, cls, _ESTIMATOR)
        _check_finite(v[:42], "EstimatorStatusMsg")
        if min(v[13:22]) < 0 or min(v[29:37]) < 0 or min(v[40:42]) < 0:
            raise WireError("EstimatorStatusMsg: a negative deviation, test ratio, age or variance")
        a = np.array
        return cls(v[0], a(v[1:13]), a(v[13:16]), a(v[16:19]), a(v[19:22]), a(v[22:25]), a(v[25:28]), v[28],
                   *v[29:37], a(v[37:40]), v[40], v[41], bool(v[42]), *v[43:47])


# --------------------------------------------------------------------------
# Flight logs (link -> controller on Keys.request): the MAVLink log protocol's list, bytes and erase
# --------------------------------------------------------------------------
MAX_LOG_ENTRIES = 1000  # logs one listing names at most (the oldest beyond are left out)
MAX_LOG_CHUNK = 1 << 15  # bytes one LogDataRequest may ask for (a reply must fit one zenoh batch, 64 KiB)
_LOG_ENTRY = struct.Struct("<II")


@_message(40)  # 40 and up: flight logs
@dataclass(frozen=True)
class LogListRequest(_EmptyBody):
    """The controller's flight logs, oldest first; answered with a :class:`LogListReply`."""


@_message(41)
@dataclass(frozen=True)
class LogListReply:
    """``entries``: (name, UTC start in s, size in bytes) of each log, oldest first (a log's index is its id)."""

    result: Result
    entries: tuple[tuple[str, int, int], ...] = ()
    text: str = ""

    def encode(self) -> bytes:
        entries = self.entries[-MAX_LOG_ENTRIES:]
        parts = [self._HEAD, struct.pack("<BH", int(self.result), len(entries))]
        for name, utc_s, size in entries:
            parts.append(_text(name, 64) + _LOG_ENTRY.pack(int(utc_s) & 0xFFFFFFFF, min(int(size), 0xFFFFFFFF)))
        parts.append(_text(self.text, 200))
        return b"".join(parts)

    @classmethod
    def decode(cls, buf) -> "LogListReply":
        body = bytes(_body(buf, cls))
        if len(body) < 3:
            raise WireError("LogListReply: truncated")
        result, n = struct.unpack_from("<BH", body, 0)
        if n > MAX_LOG_ENTRIES:
            raise WireError(f"LogListReply: {n} entries, at most {MAX_LOG_ENTRIES}")
        off, entries = 3, []
        for _ in range(n):
            name, off = _read_text(body, off, "LogListReply")
            if off + _LOG_ENTRY.size > len(body):
                raise WireError("LogListReply: truncated entry")
            entries.append((name, *_LOG_ENTRY.unpack_from(body, off)))
            off += _LOG_ENTRY.size
        text, off = _read_text(body, off, "LogListReply")
        if off != len(body):
            raise WireError("LogListReply: trailing bytes")
        try:
            result = Result(result)
        except ValueError as exc:
            raise WireError(f"LogListReply: unknown result {result}") from exc
        return cls(result, tuple(entries), text)


@_message(42)
@dataclass(frozen=True)
class LogDataRequest:
    """``count`` bytes (at most :data:`MAX_LOG_CHUNK`) of log ``name`` from ``offset``; a :class:`LogDataReply`."""

    name: str
    offset: int
    count: int

    def encode(self) -> bytes:
        return self._HEAD + _LOG_ENTRY.pack(self.offset, self.count) + _text(self.name, 64)

    @classmethod
    def decode(cls, buf) -> "LogDataRequest":
        body = bytes(_body(buf, cls))
        if len(body) < _LOG_ENTRY.size:
            raise WireError("LogDataRequest: truncated")
        offset, count = _LOG_ENTRY.unpack_from(body, 0)
        name, off = _read_text(body, _LOG_ENTRY.size, "LogDataRequest")
        if off != len(body):
            raise WireError("LogDataRequest: trailing bytes")
        if count > MAX_LOG_CHUNK:
            raise WireError(f"LogDataRequest: {count} bytes, at most {MAX_LOG_CHUNK}")
        return cls(name, offset, count)


@_message(43)
@dataclass(frozen=True)
class LogDataReply:
    """The bytes of a :class:`LogDataRequest` from ``offset`` (fewer at the log's end, none past it)."""

    result: Result
    offset: int = 0
    data: bytes = b""
    text: str = ""

    def encode(self) -> bytes:
        if len(self.data) > MAX_LOG_CHUNK:
            raise WireError(f"LogDataReply: {len(self.data)} bytes, at most {MAX_LOG_CHUNK}")
        return (self._HEAD + struct.pack("<BII", int(self.result), self.offset, len(self.data)) + self.data
                + _text(self.text, 200))

    @classmethod
    def decode(cls, buf) -> "LogDataReply":
        body = bytes(_body(buf, cls))
        if len(body) < 9:
            raise WireError("LogDataReply: truncated")
        result, offset, n = struct.unpack_from("<BII", body, 0)
        if n > MAX_LOG_CHUNK or 9 + n > len(body):
            raise WireError("LogDataReply: bad length")
        text, off = _read_text(body, 9 + n, "LogDataReply")
        if off != len(body):
            raise WireError("LogDataReply: trailing bytes")
        try:
            result = Result(result)
        except ValueError as exc:
            raise WireError(f"LogDataReply: unknown result {result}") from exc
        return cls(result, offset, body[9:9 + n], text)


@_message(44)
@dataclass(frozen=True)
class LogEraseRequest(_EmptyBody):
    """Remove the controller's closed flight logs; answered with a :class:`Reply` (text: how many)."""
