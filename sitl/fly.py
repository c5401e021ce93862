"""``vtol-sitl fly MISSION``: fly a mission file headless, in lockstep, as fast as it goes.

What it does, in order:

1. reads the mission (``.waypoints`` or ``.plan``, :mod:`link.mission_files`) and
   checks that the vehicle flies every item;
2. starts simulator, controller and MAVLink adapter (:class:`sitl.runtime.launcher.Stack`)
   with the simulator unpaced (``--speed 0``), the adapter's home set to the
   mission's home and its MAVLink sent to a UDP port this process listens on;
3. as a ground station, with pymavlink: waits for the HEARTBEAT, uploads the
   mission (MISSION_COUNT, answering each MISSION_REQUEST_INT with
   MISSION_ITEM_INT, until MISSION_ACK), arms (COMMAND_LONG
   MAV_CMD_COMPONENT_ARM_DISARM), starts it (MAV_CMD_MISSION_START), counts
   MISSION_ITEM_REACHED and waits for the landing (the last item reached and
   EXTENDED_SYS_STATE on the ground, or the vehicle disarmed);
4. stops the stack and joins, by step number, the simulator's recording of
   every control period (the true state) with the controller's StatusMsg
   (the reference it tracked and its ESO estimates), heard over zenoh;
5. writes into the output folder: ``gcs.tlog`` (every MAVLink message this
   ground station sent and received), ``vehicle.tlog`` (the adapter's),
   ``flight.csv`` (the joined table), ``sim-record.csv`` (the simulator's
   recording), ``path.png``, ``errors.png``, ``eso.png`` and ``summary.json``;
   prints the RMS tracking error per axis.

The tracking error is the position minus the controller's reference while
the mission is flown (mode MISSION, from the start of the takeoff to the
touchdown of the landing).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["FlightError", "GroundStation", "FlightResult", "fly", "main"]

GCS_SYSID = 255
GCS_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER
MISSION_TIMEOUT_S = 1.5  # MAVLink mission protocol default
MISSION_RETRIES = 5
COMMAND_TIMEOUT_S = 2.0
COMMAND_RETRIES = 3
AIRBORNE_M = 0.01  # m above the ground plane (at home, down = 0): counted as flying
STATUS_STALL_S = 10.0  # s of wall time without a controller StatusMsg: the flight is declared stuck


class FlightError(RuntimeError):
    """The vehicle refused something or the flight did not finish (one line for the user)."""


# --------------------------------------------------------------------------
# The ground station
# --------------------------------------------------------------------------
def _mavutil():
    os.environ["MAVLINK20"] = "1"  # before the dialect is (re)loaded
    from pymavlink import mavutil

    if mavutil.mavlink is None or not mavutil.mavlink20() or "v20" not in mavutil.mavlink.__name__:
        mavutil.set_dialect("all")
    return mavutil


@dataclass
class Observed:
    """What the ground station has heard."""

    heartbeat: object | None = None
    armed: bool = False
    ever_armed: bool = False
    landed_state: int | None = None
    ever_in_air: bool = False
    reached: set[int] = field(default_factory=set)
    current: int | None = None
    statustext: list[str] = field(default_factory=list)
    time_boot_ms: int = 0


class GroundStation:
    """A pymavlink ground station on ``udpin:127.0.0.1:<port>``, recording a tlog of both directions."""

    def __init__(self, port: int, tlog: Path | None = None, target_system: int = 1,
                 target_component: int = 1) -> None:
        self.mavutil = _mavutil()
        self.mavlink = self.mavutil.mavlink
        self.conn = self.mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=GCS_SYSID, source_component=GCS_COMPID, dialect="all")
        self.target_system = target_system
        self.target_component = target_component
        self.seen = Observed()
        self._tlog = open(tlog, "wb") if tlog is not None else None
        if self._tlog is not None:
            # .tlog: each message as sent or received, after a big-endian 64-bit time in microseconds.
            self.conn.message_hooks.append(lambda conn, msg: self._log(msg))  # received
            self.conn.mav.set_send_callback(self._log)  # sent

    def _log(self, msg) -> None:
        if self._tlog is not None and msg.get_type() != "BAD_DATA":
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())

    def close(self) -> None:
        try:
            if self._tlog is not None:
                self._tlog.close()
                self._tlog = None
        finally:
            self.conn.close()

    # ------------------------------------------------------------ receiving
    def recv(self, timeout: float):
        """The next message from the vehicle (bookkeeping done), or None after ``timeout`` s."""
        msg = self.conn.recv_match(blocking=True, timeout=max(timeout, 0.0))
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if msg.get_srcSystem() != self.target_system:
            return None
        m = self.mavlink
        t = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.seen.time_boot_ms = max(self.seen.time_boot_ms, int(msg.time_boot_ms))
        if t == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
            self.seen.heartbeat = msg
            self.seen.armed = bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED)
            self.seen.ever_armed |= self.seen.armed
        elif t == "EXTENDED_SYS_STATE":
            self.seen.landed_state = msg.landed_state
            if msg.landed_state in (m.MAV_LANDED_STATE_IN_AIR, m.MAV_LANDED_STATE_TAKEOFF,
                                    m.MAV_LANDED_STATE_LANDING):
                self.seen.ever_in_air = True
        elif t == "MISSION_ITEM_REACHED":
            self.seen.reached.add(int(msg.seq))
        elif t == "MISSION_CURRENT":
            self.seen.current = int(msg.seq)
        elif t == "STATUSTEXT":
            self.seen.statustext.append(msg.text)
        return msg

    def wait(self, types: set[str], timeout: float, accept=None):
        """The first message of one of ``types`` (and ``accept(msg)``) within ``timeout`` s, or None."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.recv(min(left, 0.1))
            if msg is not None and msg.get_type() in types and (accept is None or accept(msg)):
                return msg

    def wait_heartbeat(self, timeout: float = 30.0) -> None:
        """Wait for a HEARTBEAT saying the vehicle is ready (STANDBY or ACTIVE)."""
        ready = (self.mavlink.MAV_STATE_STANDBY, self.mavlink.MAV_STATE_ACTIVE)
        if self.wait({"HEARTBEAT"}, timeout, lambda h: h.get_srcComponent() == self.target_component
                     and h.system_status in ready) is None:
            raise FlightError(f"no HEARTBEAT (standby) from system {self.target_system} within {timeout:g} s")

    # ------------------------------------------------------------ mission upload
    def upload(self, mission) -> int:
        """Upload ``mission.items`` as sequence 0..N-1 (MAVLink mission protocol, INT messages)."""
        from link.mission_files import mission_item_int

        m = self.mavlink
        items = mission.items
        n = len(items)
        count = m.MAVLink_mission_count_message(self.target_system, self.target_component, n,
                                                m.MAV_MISSION_TYPE_MISSION)
        self.conn.mav.send(count)
        retries = 0
        while True:
            msg = self.wait({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"}, MISSION_TIMEOUT_S,
                            lambda x: getattr(x, "mission_type", 0) == m.MAV_MISSION_TYPE_MISSION
                            and x.target_system == GCS_SYSID)
            if msg is None:
                retries += 1
                if retries > MISSION_RETRIES:
                    raise FlightError(f"mission upload: no answer from the vehicle after {MISSION_RETRIES} retries")
                self.conn.mav.send(count)  # the vehicle re-requests anything it is missing
                continue
            retries = 0
            if msg.get_type() == "MISSION_ACK":
                if msg.type != m.MAV_MISSION_ACCEPTED:
                    name = m.enums["MAV_MISSION_RESULT"].get(msg.type)
                    raise FlightError(f"the vehicle refused the mission: {name.name if name else msg.type}")
                return n
            seq = int(msg.seq)
            if not 0 <= seq < n:
                continue
            self.conn.mav.send(mission_item_int(items[seq], seq, self.target_system, self.target_component))

    # ------------------------------------------------------------ commands
    def command(self, command: int, *params: float, what: str = "") -> None:
        """COMMAND_LONG with retries until COMMAND_ACK; raises unless accepted."""
        m = self.mavlink
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(COMMAND_RETRIES):
            self.conn.mav.send(m.MAVLink_command_long_message(
                self.target_system, self.target_component, command, attempt, *p))
            ack = self.wait({"COMMAND_ACK"}, COMMAND_TIMEOUT_S, lambda a: a.command == command)
            if ack is None:
                continue
            if ack.result == m.MAV_RESULT_IN_PROGRESS:
                ack = self.wait({"COMMAND_ACK"}, 10.0, lambda a: a.command == command
                                and a.result != m.MAV_RESULT_IN_PROGRESS)
                if ack is None:
                    break
            if ack.result != m.MAV_RESULT_ACCEPTED:
                name = m.enums["MAV_RESULT"].get(ack.result)
                last = f" ({self.seen.statustext[-1]})" if self.seen.statustext else ""
                raise FlightError(f"{what or command}: {name.name if name else ack.result}{last}")
            return
        raise FlightError(f"{what or command}: no COMMAND_ACK after {COMMAND_RETRIES} tries")

    def arm(self) -> None:
        self.command(self.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, what="arm")

    def start_mission(self) -> None:
        self.command(self.mavlink.MAV_CMD_MISSION_START, 0.0, 0.0, what="mission start")


# --------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------
class Progress:
    """``[#####.....]  42.0/140 s simulated  11.3x real time  item 12/35`` on stderr."""

    def __init__(self, total_s: float, n_items: int, enabled: bool = True, stream=sys.stderr) -> None:
        self.total = max(total_s, 1.0)
        self.n = n_items
        self.enabled = enabled
        self.stream = stream
        self.tty = stream.isatty()
        self._last_print = 0.0
        self._last_decile = -1
        self._w0 = time.monotonic()
        self._t0: float | None = None
        self._rate = 0.0
        self._hist: list[tuple[float, float]] = []

    def update(self, sim_t: float, reached: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = sim_t
        self._hist.append((now, sim_t))
        while len(self._hist) > 2 and now - self._hist[0][0] > 2.0:
            self._hist.pop(0)
        (w_a, t_a), (w_b, t_b) = self._hist[0], self._hist[-1]
        if w_b > w_a:
            self._rate = (t_b - t_a) / (w_b - w_a)
        done = sim_t - self._t0
        frac = 1.0 if final else min(done / self.total, 0.99)
        width = 30
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        line = (f"[{bar}] {done:6.1f}/{self.total:.0f} s simulated  {self._rate:5.1f}x real time  "
                f"item {reached}/{self.n}")
        if self.tty:
            if final or now - self._last_print > 0.2:
                self.stream.write("\r" + line + ("\n" if final else ""))
                self.stream.flush()
                self._last_print = now
        else:
            decile = int(frac * 10)
            if final or decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(line + "\n")
                self.stream.flush()


def estimate_duration(mission) -> float:
    """s, a rough flight time of ``mission`` (for the progress bar only)."""
    from link.mission_files import GLOBAL_FRAMES, mavlink as m
    from link.spiral_mission import geodetic_to_ned

    speed = 2.0
    pts = [(0.0, 0.0, 0.0)]
    total = 0.0
    for it in mission.items:
        if it.command == m.MAV_CMD_DO_CHANGE_SPEED and it.params[1] > 0:
            speed = it.params[1]
            continue
        if it.frame in GLOBAL_FRAMES:
            alt = it.alt if it.frame in (m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) \
                else it.alt - mission.home.alt
            n, e, _ = geodetic_to_ned(mission.home, it.lat, it.lon, mission.home.alt)
            p = (n, e, -alt)
        else:
            p = (it.lat, it.lon, it.alt)
        if it.command == m.MAV_CMD_NAV_TAKEOFF:
            p = (pts[-1][0], pts[-1][1], p[2])
            total += abs(p[2] - pts[-1][2]) / 1.0 + 3.0
        elif it.command == m.MAV_CMD_NAV_LAND:
            total += math.dist(pts[-1][:2], p[:2]) / speed + abs(pts[-1][2]) / 0.6 + 4.0
            p = (p[0], p[1], 0.0)
        else:
            total += math.dist(pts[-1], p) / speed
            if it.command == m.MAV_CMD_NAV_LOITER_TIME:
                total += it.params[0]
        pts.append(p)
    return total + 3.0


# --------------------------------------------------------------------------
# The flight
# --------------------------------------------------------------------------
@dataclass
class FlightResult:
    mission: str
    items: int
    items_reached: int
    landed: bool
    rms_m: list[float]
    max_error_m: float
    sim_s: float
    wall_s: float
    realtime_factor: float
    output: str = ""
    startup_wall_s: float = 0.0
    samples: int = 0
    environment: dict = field(default_factory=dict)  # estimator, sensors, wind, seed

    def summary(self) -> dict:
        return {
            "mission": self.mission, "items": self.items, "items_reached": self.items_reached,
            "landed": self.landed, "rms_m": self.rms_m, "max_error_m": self.max_error_m,
            "sim_s": self.sim_s, "wall_s": self.wall_s, "realtime_factor": self.realtime_factor,
            "output": self.output, "startup_wall_s": self.startup_wall_s, "samples": self.samples,
            **self.environment,
        }


def _status_log(session, keys):
    """Subscribe to the controller's StatusMsg; returns (payload list, subscriber)."""
    payloads: list[bytes] = []
    append = payloads.append
    sub = session.declare_subscriber(keys.status, lambda s: append(s.payload.to_bytes()))
    return payloads, sub


def _last_t(payloads: list[bytes]) -> float | None:
    from controller.transport import wire

    for buf in reversed(payloads[-4:]):
        try:
            return wire.StatusMsg.decode(buf).t
        except wire.WireError:
            continue
    return None


def fly(mission_path: str | Path, output: str | Path, *, timeout: float = 900.0, speed: float = 0.0,
        disturbance: str | None = None, progress: bool = True, plots: bool = True,
        stack_options: dict | None = None, log=print, estimator: str = "ekf", sensors: bool = True,
        wind: str = "none", seed: int = 0) -> FlightResult:
    """Fly ``mission_path`` headless; write the outputs into ``output``; return the summary.

    The controller flies on ``estimator`` ("ekf": the EKF on the simulated
    sensors; "truth": the simulator's state), in ``wind`` turbulence, with
    the sensor noise and turbulence of ``seed``.
    """
    import dataclasses

    from controller.transport.keys import Keys
    from link.mission_files import check_flyable, read_mission
    from sitl.runtime.launcher import Stack, StackOptions, flight_environment_args, free_udp_port

    mission_path = Path(mission_path)
    mission = read_mission(mission_path)
    check_flyable(mission)
    estimate = estimate_duration(mission)
    sim_limit = 2.0 * estimate + 120.0  # s simulated: the simulator stops there whatever happens
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    record = out / "sim-record.csv"
    w_start = time.monotonic()
    gcs_port = free_udp_port()
    home = mission.home
    sim_env, ctl_env = flight_environment_args(estimator, sensors, wind, seed)
    sim_args = ["--duration", f"{sim_limit:.0f}"] + (["--disturbance", disturbance] if disturbance else []) + sim_env
    opts = StackOptions(
        vehicles=1, speed=speed, home=f"{home.lat!r},{home.lon!r},{home.alt!r}", gcs_port=gcs_port,
        mavsdk=False, fixed_vehicle_ports=False, log_dir=out / "logs", record=record,
        tlog=out / "vehicle.tlog", sim_args=sim_args, controller_args=ctl_env,
    )
    extra = dict(stack_options or {})
    if "controller_args" in extra:  # e.g. --controller: after the estimator's
        extra["controller_args"] = ctl_env + list(extra["controller_args"])
    opts = dataclasses.replace(opts, **extra)
    stack = Stack(opts)
    gcs = GroundStation(gcs_port, out / "gcs.tlog")

    status_payloads: list[bytes] = []
    sub = None
    try:
        log(f"starting simulator, controller and MAVLink adapter (logs in {stack.log_dir})")
        stack.start()
        payloads, sub = _status_log(stack.session, Keys(stack.ports[0].vehicle))
        status_payloads = payloads
        gcs.wait_heartbeat()
        startup = time.monotonic() - w_start
        n = gcs.upload(mission)
        log(f"uploaded {n} items from {mission_path}")
        gcs.arm()
        gcs.start_mission()
        w0 = time.monotonic()
        t_start = _last_t(payloads)
        bar = Progress(estimate, n, enabled=progress)
        last = n - 1
        done_at = None
        seen_status, status_wall = len(payloads), time.monotonic()
        while True:
            dead = stack.dead()
            if dead is not None:
                if dead.name == "sim" and dead.returncode == 0:
                    raise FlightError(f"the flight did not finish within {sim_limit:.0f} s of simulated time "
                                      f"({len(gcs.seen.reached)}/{n} items reached)")
                raise FlightError(f"{dead.why()} (log: {dead.log_path})")
            gcs.recv(0.05)
            if len(payloads) != seen_status:
                seen_status, status_wall = len(payloads), time.monotonic()
            elif time.monotonic() - status_wall > STATUS_STALL_S:
                ctl = stack.log_dir / "controller-1.log"
                raise FlightError(f"no status from the controller for {STATUS_STALL_S:g} s (log: {ctl})")
            t_now = _last_t(payloads)
            if t_start is None:
                t_start = t_now
            if t_now is not None:
                bar.update(t_now, len(gcs.seen.reached))
            s = gcs.seen
            on_ground = s.landed_state == gcs.mavlink.MAV_LANDED_STATE_ON_GROUND
            if last in s.reached and (on_ground or not s.armed):
                if done_at is None:
                    done_at = time.monotonic()
                # a moment more for the last status and the disarm
                if time.monotonic() - done_at > 0.5:
                    break
            if s.ever_armed and not s.armed and s.ever_in_air and on_ground and last not in s.reached:
                break  # disarmed on the ground before the end: report what was reached
            if time.monotonic() - w0 > timeout:
                raise FlightError(f"the flight did not finish within {timeout:g} s of wall time "
                                  f"({len(s.reached)}/{n} items reached)")
        wall = time.monotonic() - w0
        if t_now is not None:
            bar.update(t_now, len(gcs.seen.reached), final=True)
        landed = last in gcs.seen.reached and gcs.seen.ever_in_air
    finally:
        if sub is not None:
            try:
                sub.undeclare()
            except Exception:
                pass
        stack.stop()
        gcs.close()
    table = join_flight(record, status_payloads)
    write_flight_csv(table, out / "flight.csv")
    err, mask = tracking_error(table)
    rms = np.sqrt(np.mean(err[mask] ** 2, axis=0)) if mask.any() else np.full(3, math.nan)
    max_err = float(np.max(np.linalg.norm(err[mask], axis=1))) if mask.any() else math.nan
    sim_s = float(t_now - t_start) if t_now is not None and t_start is not None else 0.0
    result = FlightResult(
        mission=str(mission_path), items=len(mission.items), items_reached=len(gcs.seen.reached),
        landed=bool(landed), rms_m=[float(v) for v in rms], max_error_m=max_err, sim_s=sim_s,
        wall_s=float(wall), realtime_factor=float(sim_s / wall) if wall > 0 else 0.0,
        output=str(out), startup_wall_s=float(startup), samples=int(mask.sum()),
        environment={"estimator": estimator, "sensors": bool(sensors), "wind": wind, "seed": int(seed)},
    )
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    if plots:
        write_plots(table, mask, mission, out, mission_path.stem)
    return result


# --------------------------------------------------------------------------
# Data: the simulator's recording joined with the controller's status
# --------------------------------------------------------------------------
FLIGHT_COLUMNS = (
    ["seq", "t", "mode", "armed", "mission_current", "mission_reached"]
    + [f"pos_{a}" for a in "ned"] + [f"vel_{a}" for a in "ned"]
    + [f"ref_{a}" for a in "ned"] + [f"err_{a}" for a in "ned"]
    + ["roll", "pitch", "yaw", "yaw_ref", "thrust_d"]
    + [f"eso_acc_{a}" for a in "ned"] + [f"eso_rot_{a}" for a in "xyz"]
)


def join_flight(record_csv: Path, status_payloads: list[bytes]) -> dict[str, np.ndarray]:
    """One row per StatusMsg whose step the simulator recorded: state, reference, error, estimates."""
    from controller.math import mrp
    from controller.transport import wire
    from controller.model.state import POS, REF_POS, REF_YAW, SIGMA, VEL

    statuses = []
    for buf in status_payloads:
        try:
            statuses.append(wire.StatusMsg.decode(buf))
        except wire.WireError:
            continue
    if not Path(record_csv).is_file():
        raise FlightError(f"the simulator left no recording ({record_csv})")
    rec = np.loadtxt(record_csv, delimiter=",", skiprows=1, ndmin=2)
    if rec.size == 0:
        raise FlightError("the simulator's recording is empty")
    seq_index = {int(s): i for i, s in enumerate(rec[:, 0])}
    rows = []
    for st in statuses:
        i = seq_index.get(int(st.seq))
        if i is None:
            continue
        x = rec[i, 2:18]
        if abs(rec[i, 1] - st.t) > 1e-9:
            continue  # a status not of this step (should not happen)
        pos, vel = x[POS], x[VEL]
        ref = st.reference[REF_POS]
        eul = mrp.to_euler(np.ascontiguousarray(x[SIGMA]))
        rows.append([st.seq, st.t, int(st.mode), int(st.armed), st.mission_current, st.mission_reached,
                     *pos, *vel, *ref, *(pos - ref), *eul, st.reference[REF_YAW], st.thrust_d,
                     *st.dist_accel_ned, *st.dist_rot])
    if not rows:
        raise FlightError("no controller status matched the simulator's recording")
    arr = np.array(sorted(rows, key=lambda r: r[0]), dtype=float)
    return {name: arr[:, k] for k, name in enumerate(FLIGHT_COLUMNS)}


def tracking_error(table: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) position error, and the mask of the samples flown in mode MISSION off the ground.

    On the ground the reference may lead the vehicle (a takeoff ramping up,
    a landing descending until the touchdown is confirmed) with nothing to
    track it: those samples are not tracking error.
    """
    from controller.model.enums import Mode

    err = np.column_stack([table["err_n"], table["err_e"], table["err_d"]])
    airborne = table["pos_d"] < -AIRBORNE_M
    mask = (table["mode"] == int(Mode.MISSION)) & (table["armed"] > 0) & airborne
    return err, mask


def write_flight_csv(table: dict[str, np.ndarray], path: Path) -> None:
    ints = {"seq", "mode", "armed", "mission_current", "mission_reached"}
    cols = [table[c] for c in FLIGHT_COLUMNS]
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(",".join(FLIGHT_COLUMNS) + "\n")
        for k in range(len(cols[0])):
            f.write(",".join(str(int(c[k])) if name in ints else repr(float(c[k]))
                             for name, c in zip(FLIGHT_COLUMNS, cols)) + "\n")


def write_plots(table: dict[str, np.ndarray], mask: np.ndarray, mission, out: Path,
                name: str = "mission") -> list[Path]:
    """path.png (3-D path and reference), errors.png (per axis), eso.png (ESO estimates)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from link.mission_files import GLOBAL_FRAMES
    from link.spiral_mission import geodetic_to_ned

    t = table["t"]
    written = []
    # 3-D path: north, east, altitude (up), actual and reference, mission waypoints.
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(table["ref_n"], table["ref_e"], -table["ref_d"], "--", color="tab:orange", lw=1.2, label="reference")
    ax.plot(table["pos_n"], table["pos_e"], -table["pos_d"], color="tab:blue", lw=1.0, label="flown")
    wps = [geodetic_to_ned(mission.home, it.lat, it.lon, mission.home.alt) + (it.alt,)
           for it in mission.items if it.frame in GLOBAL_FRAMES]
    if wps:
        w = np.array(wps)
        ax.scatter(w[:, 0], w[:, 1], w[:, 3], s=8, color="k", label="waypoints")
    span = [np.ptp(np.r_[table["pos_n"], table["ref_n"]]), np.ptp(np.r_[table["pos_e"], table["ref_e"]]),
            np.ptp(np.r_[table["pos_d"], table["ref_d"]])]
    ax.set_box_aspect([max(v, 1.0) for v in span])  # metres look like metres on every axis
    ax.set_xlabel("north (m)")
    ax.set_ylabel("east (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_title(f"{name}: flown vs reference")
    ax.legend(loc="upper left")
    fig.tight_layout()
    written.append(out / "path.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    # Errors per axis.
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, a in zip(axes, "ned"):
        e = table[f"err_{a}"]
        ax.plot(t, np.where(mask, e, np.nan), lw=0.8)
        rms = float(np.sqrt(np.mean(e[mask] ** 2))) if mask.any() else math.nan
        ax.set_ylabel(f"{a} error (m)")
        ax.set_title(f"{'north east down'.split()['ned'.index(a)]}: RMS {rms:.4f} m", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("simulated time (s)")
    fig.tight_layout()
    written.append(out / "errors.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    # ESO estimates.
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for a in "ned":
        axes[0].plot(t, table[f"eso_acc_{a}"], lw=0.8, label=a)
    axes[0].set_ylabel("translational (m/s^2)")
    axes[0].set_title("ESO estimates of the compound disturbances", fontsize=9)
    for a in "xyz":
        axes[1].plot(t, table[f"eso_rot_{a}"], lw=0.8, label=a)
    axes[1].set_ylabel("rotational (rad/s^2)")
    axes[1].set_xlabel("simulated time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    written.append(out / "eso.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------
def build_parser(prog: str = "vtol-sitl fly") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="Fly a mission headless in lockstep, as fast as it goes: start the stack, upload the "
                    "mission over MAVLink, arm, start, wait for the landing, report the tracking error.",
    )
    p.add_argument("mission", metavar="MISSION", help="a .waypoints (QGC WPL 110) or .plan file")
    p.add_argument("--output", "-o", default=None, metavar="DIR",
                   help="output folder (default out/<mission name>)")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH", help="write the summary here too")
    p.add_argument("--speed", type=float, default=0.0,
                   help="simulator pacing: 0 = as fast as lockstep allows (default), 1 = real time")
    p.add_argument("--disturbance", choices=("none", "paper"), default=None,
                   help="external disturbance (default: the simulator's, none)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="controller of controller/scenarios/paper.toml (default: the controller process's, "
                        "wang_su_repaired)")
    p.add_argument("--timeout", type=float, default=900.0, metavar="S",
                   help="wall seconds the flight may take (default 900)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from sitl.runtime.launcher import add_flight_environment_arguments

    add_flight_environment_arguments(p)
    return p


def _make_parent(path: Path) -> None:
    """Create the folder an output file goes into, as ``--output`` does, or say why not."""
    try:
        path.resolve().parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FlightError(f"--json {path}: cannot create its folder ({exc.strerror or exc})") from None


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt  # so the stack is stopped on the way out


def main(argv: list[str] | None = None, prog: str = "vtol-sitl fly") -> int:
    import signal

    args = build_parser(prog).parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    path = Path(args.mission)
    out = Path(args.output) if args.output else Path("out") / path.stem
    if args.json_path:
        _make_parent(Path(args.json_path))  # before the flight, so a bad path costs no flight
    extra = {"controller_args": ["--controller", args.controller]} if args.controller else None
    res = fly(path, out, timeout=args.timeout, speed=args.speed, disturbance=args.disturbance,
              progress=not args.no_progress, plots=not args.no_plots, stack_options=extra,
              estimator=args.estimator, sensors=not args.no_sensors, wind=args.wind, seed=args.seed)
    rms = ", ".join(f"{v:.4f}" for v in res.rms_m)
    print(f"{'landed' if res.landed else 'NOT landed'}: {res.items_reached}/{res.items} items reached; "
          f"RMS tracking error [north, east, down] = [{rms}] m, max {res.max_error_m:.4f} m; "
          f"{res.sim_s:.1f} s simulated in {res.wall_s:.1f} s ({res.realtime_factor:.1f}x real time)")
    print(f"wrote {out}/: flight.csv, gcs.tlog, vehicle.tlog, sim-record.csv, summary.json"
          + ("" if args.no_plots else ", path.png, errors.png, eso.png"))
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(res.summary(), indent=2) + "\n")
    return 0 if res.landed and res.items_reached == res.items else 1


if __name__ == "__main__":
    sys.exit(main())
