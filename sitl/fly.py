"""``vtol-sitl fly MISSION``: fly a mission file headless, in lockstep, as fast as it goes.

What it does, in order:

1. reads the mission (``.waypoints`` or ``.plan``, :mod:`link.mission_files`) and
   checks that the vehicle flies every item;
2. starts simulator, controller and MAVLink adapter (:class:`sitl.runtime.launcher.Stack`)
   with the simulator unpaced (``--speed 0``), the adapter's home set to the
   mission's home and its MAVLink sent to a UDP port this process listens on;
3. as a ground station (:class:`link.gcs.GroundStation`): waits until the
   vehicle is ready, uploads the mission (MISSION_COUNT, answering each
   MISSION_REQUEST_INT with MISSION_ITEM_INT, until MISSION_ACK), arms
   (COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM), starts it
   (MAV_CMD_MISSION_START), counts MISSION_ITEM_REACHED and waits for the
   landing (the last item reached and EXTENDED_SYS_STATE on the ground, or
   the vehicle disarmed);
4. stops the stack and joins, by step number, the simulator's recording of
   every control period (the true state) with the controller's StatusMsg
   (the reference it tracked and its ESO estimates), heard over zenoh
   (:mod:`sitl.report`);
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
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["FlightError", "FlightResult", "Progress", "estimate_duration", "fly", "main"]

READY_TIMEOUT_S = 30.0  # s for the vehicle to say it is ready once the stack is up
STATUS_STALL_S = 10.0  # s of wall time without a controller StatusMsg: the flight is declared stuck


class FlightError(RuntimeError):
    """The vehicle refused something or the flight did not finish (one line for the user)."""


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
    from pymavlink.dialects.v20 import all as m

    from link.mission.item import GLOBAL_FRAMES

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
            n, e, _ = mission.home.to_ned(it.lat, it.lon, mission.home.alt)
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
    """What ``fly`` reports (``summary.json``)."""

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
    from controller.transport.ports import free_udp_port
    from link.gcs import GroundStation, GroundStationError
    from link.mission_files import check_flyable, read_mission
    from sitl import report
    from sitl.runtime.launcher import Stack, StackOptions, flight_environment_args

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
    gcs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", tlog=out / "gcs.tlog")

    status_payloads: list[bytes] = []
    sub = None
    try:
        log(f"starting simulator, controller and MAVLink adapter (logs in {stack.log_dir})")
        stack.start()
        payloads, sub = _status_log(stack.session, Keys(stack.ports[0].vehicle))
        status_payloads = payloads
        gcs.wait_ready(READY_TIMEOUT_S)
        startup = time.monotonic() - w_start
        n = len(mission.items)
        gcs.upload(mission.items, check=True)
        log(f"uploaded {n} items from {mission_path}")
        gcs.arm(check=True)
        gcs.start_mission(check=True)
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
    except GroundStationError as exc:
        raise FlightError(str(exc)) from None
    finally:
        if sub is not None:
            try:
                sub.undeclare()
            except Exception:
                pass
        stack.stop()
        gcs.close()
    try:
        table = report.join_flight(record, status_payloads)
    except report.ReportError as exc:
        raise FlightError(str(exc)) from None
    report.write_flight_csv(table, out / "flight.csv")
    rms, max_err, samples = report.error_summary(table)
    sim_s = float(t_now - t_start) if t_now is not None and t_start is not None else 0.0
    result = FlightResult(
        mission=str(mission_path), items=len(mission.items), items_reached=len(gcs.seen.reached),
        landed=bool(landed), rms_m=rms, max_error_m=max_err, sim_s=sim_s,
        wall_s=float(wall), realtime_factor=float(sim_s / wall) if wall > 0 else 0.0,
        output=str(out), startup_wall_s=float(startup), samples=samples,
        environment={"estimator": estimator, "sensors": bool(sensors), "wind": wind, "seed": int(seed)},
    )
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    if plots:
        report.write_plots(table, report.tracking_error(table)[1], mission, out, mission_path.stem)
    return result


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
