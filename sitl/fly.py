"""``vtol-sitl fly MISSION``: fly a mission headless, in lockstep, as fast as it goes, the same every time.

What it does, in order:

1. reads the mission (``.waypoints`` or ``.plan``, :mod:`link.mission.files`) and
   checks that the vehicle flies every item;
2. starts simulator, controller and MAVLink adapter as a stepped
   :class:`sitl.api.Vehicle`: the simulator's clock stands still at the first
   state (answered by the controller) and runs only when told to; the
   adapter's home is the mission's home;
3. as a ground station (:class:`link.gcs.GroundStation`), while the clock
   stands: waits until the vehicle is ready, uploads a ``.plan``'s fence and rally points, then
   the mission (each: MISSION_COUNT of its mission type, answering each MISSION_REQUEST_INT with MISSION_ITEM_INT,
   until MISSION_ACK), arms (COMPONENT_ARM_DISARM) and starts it
   (MAV_CMD_MISSION_START). So the mission starts at simulated time 0
   whatever the wall clock or the machine's load;
4. runs the clock until the last item is reached and the vehicle is on the
   ground or disarmed, or it was disarmed on the ground before the end: a
   look every second of simulated time at the controller's status and the
   true state, made by the simulator's clock itself, which stands still only
   where the flight is over (``Vehicle.run_until_flight_over``);
5. stops the stack and joins, by step number, the simulator's record of
   every control period (the true state, the command) with the controller's
   (mode, reference, ESO estimates): the full-rate record (:mod:`sitl.report`);
6. writes into the output folder: ``record.parquet`` (or ``record.csv`` with
   ``--record-format csv``), ``flight.ulg`` (the PX4 ULog flight log of the
   whole run, written by the controller as it flies: :mod:`controller.flightlog`;
   ``vtol-sitl log`` summarises it), ``gcs.tlog`` (every MAVLink message this ground
   station sent and received), ``vehicle.tlog`` (the adapter's), ``path.png``,
   ``errors.png``, ``eso.png``, ``summary.json`` and the processes' logs in
   ``logs/``; prints the RMS tracking error per axis.

Every figure comes from the full-rate record: the tracking error is the
position minus the controller's reference while the mission is flown (mode
MISSION, off the ground), ``sim_s`` from the first step in MISSION to the
first step disarmed after it. ``digest`` is the sha256 of the record's
canonical bytes (:func:`sitl.report.record_digest`): the same mission,
options and ``--seed`` give the same digest and the same summary, all but
the wall figures (``wall_s``, ``realtime_factor``, ``startup_wall_s``).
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

from controller.estimation.base import FLIGHT_ESTIMATOR

__all__ = ["FlightError", "FlightResult", "Progress", "estimate_duration", "fly_mission", "main",
           "WALL_KEYS"]

READY_TIMEOUT_S = 90.0  # s for the stack and a ready vehicle (numba compiles on a fresh machine)
CHECK_EVERY_S = 1.0  # s simulated between two looks at whether the flight is over
WALL_KEYS = ("wall_s", "realtime_factor", "startup_wall_s")  # the summary's figures that depend on the wall clock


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
    """s, a rough flight time of ``mission`` (for the progress bar and the simulator's time limit only)."""
    from pymavlink.dialects.v20 import all as m

    from link.mission.item import GLOBAL_FRAMES
    from link.mission.mapping import spec_of

    speed = 2.0
    pts = [(0.0, 0.0, 0.0)]
    total = 0.0
    for it in mission.items:
        if it.command == m.MAV_CMD_DO_CHANGE_SPEED and it.params[1] > 0:
            speed = it.params[1]
            continue
        if it.command == m.MAV_CMD_NAV_DELAY:
            total += max(it.params[0], 0.0)
            continue
        spec = spec_of(it.command)
        if spec is None or not spec.positional:
            continue  # no position: a jump, a return, a payload item
        if it.frame in GLOBAL_FRAMES:
            alt = it.alt if it.frame in (m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) \
                else it.alt - mission.home.alt
            n, e, _ = mission.home.to_ned(it.lat, it.lon, mission.home.alt)
            p = (n, e, -alt)
        else:
            p = (it.lat, it.lon, it.alt)
        if it.command in (m.MAV_CMD_NAV_TAKEOFF, m.MAV_CMD_NAV_VTOL_TAKEOFF):
            p = (pts[-1][0], pts[-1][1], p[2])
            total += abs(p[2] - pts[-1][2]) / 1.0 + 3.0
        elif it.command in (m.MAV_CMD_NAV_LAND, m.MAV_CMD_NAV_VTOL_LAND):
            total += math.dist(pts[-1][:2], p[:2]) / speed + abs(pts[-1][2]) / 0.6 + 4.0
            p = (p[0], p[1], 0.0)
        else:
            total += math.dist(pts[-1], p) / speed
            if it.command == m.MAV_CMD_NAV_LOITER_TIME:
                total += it.params[0]
            elif it.command == m.MAV_CMD_NAV_LOITER_TURNS:
                total += 2.0 * math.pi * abs(it.params[2]) * it.params[0] / speed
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
    steps: int = 0
    seed: int = 0
    digest: str = ""
    record: str = ""
    environment: dict = field(default_factory=dict)  # estimator, sensors, wind, seed

    def summary(self) -> dict:
        return {
            "mission": self.mission, "items": self.items, "items_reached": self.items_reached,
            "landed": self.landed, "rms_m": self.rms_m, "max_error_m": self.max_error_m,
            "sim_s": self.sim_s, "samples": self.samples, "steps": self.steps, "seed": self.seed,
            "digest": self.digest, "record": self.record, "output": self.output, **self.environment,
            "wall_s": self.wall_s, "realtime_factor": self.realtime_factor, "startup_wall_s": self.startup_wall_s,
        }


def fly_mission(mission_path: str | Path, output: str | Path, *, timeout: float = 900.0, speed: float = 0.0,
        disturbance: str | None = None, controller: str | None = None, seed: int = 0,
        record_format: str = "parquet", progress: bool = True, plots: bool = True, log=print,
        estimator: str = FLIGHT_ESTIMATOR, sensors: bool = True, wind: str = "none", gains=None,
        ulog_full_rate: bool = False) -> FlightResult:
    """Fly ``mission_path`` headless; write the outputs into ``output``; return the summary.

    The controller flies on ``estimator`` ("ekf": the EKF on the simulated
    sensors; "truth": the simulator's state), in ``wind`` turbulence, with
    the sensor noise and turbulence of ``seed``; ``gains``: a gains file
    (:mod:`controller.gains_file`) over the controller's gains;
    ``ulog_full_rate``: every topic of ``flight.ulg`` at every control step.

    ``speed``: pacing while the clock runs (0: as fast as lockstep allows,
    1: real time); ``timeout``: wall seconds the flight may take.
    """
    from link.mission.files import check_flyable, read_mission
    from sitl.api import ConditionTimeout, Vehicle, VehicleError

    mission_path = Path(mission_path)
    mission = read_mission(mission_path)
    check_flyable(mission)
    estimate = estimate_duration(mission)
    sim_limit = 2.0 * estimate + 120.0  # s simulated: the flight is given up there
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    for old in ("flight.csv", "sim-record.csv", "record.csv", "record.parquet", "flight.ulg"):
        (out / old).unlink(missing_ok=True)  # a previous flight's outputs are not this one's
    w_start = time.monotonic()
    n = len(mission.items)
    log(f"starting simulator, controller and MAVLink adapter (logs in {out / 'logs'})")
    try:
        v = Vehicle(mission_path, controller=controller, disturbance=disturbance, seed=seed, artifacts=out,
                    record_format=record_format, pace=speed, mavsdk=False, estimator=estimator, sensors=sensors,
                    wind=wind, gains=gains, check_every=CHECK_EVERY_S, ulog_full_rate=ulog_full_rate,
                    ready_timeout=READY_TIMEOUT_S)
    except VehicleError as exc:
        raise FlightError(str(exc)) from None
    try:
        startup = time.monotonic() - w_start
        v.upload_mission()
        extra = "".join(f", {len(items)} {what}" for what, items in (("fence items", mission.fence),
                                                                      ("rally points", mission.rally)) if items)
        log(f"uploaded {n} items{extra} from {mission_path}")
        v.start_mission()
        bar = Progress(estimate, n, enabled=progress)
        w0 = time.monotonic()

        def look(veh, t: float) -> None:
            if bar.enabled:
                bar.update(t, max(veh.status.mission_reached + 1, 0))
            if time.monotonic() - w0 > timeout:
                raise FlightError(f"the flight did not finish within {timeout:g} s of wall time "
                                  f"({max(veh.status.mission_reached + 1, 0)}/{n} items reached)")

        try:
            # the clock looks by itself every CHECK_EVERY_S and stands only where the flight is over
            v.run_until_flight_over(sim_limit, check_every=CHECK_EVERY_S, on_wait=look,
                                    wall_timeout=timeout + 60.0)
        except ConditionTimeout:
            raise FlightError(f"the flight did not finish within {sim_limit:.0f} s of simulated time "
                              f"({max(v.status.mission_reached + 1, 0)}/{n} items reached)") from None
        except VehicleError as exc:
            raise FlightError(str(exc)) from None
        wall = time.monotonic() - w0
        bar.update(v.t, max(v.status.mission_reached + 1, 0), final=True)
    except VehicleError as exc:
        v.close(write_record=False)
        raise FlightError(str(exc)) from None
    except BaseException:
        v.close(write_record=False)
        raise
    v.close(write_record=False)
    try:
        record = v.record()
    except VehicleError as exc:
        raise FlightError(str(exc)) from None
    from sitl import report

    path = report.write_record(record, v.record_path)
    v.remove_process_records()
    fig = report.flight_figures(record, n)
    result = FlightResult(
        mission=str(mission_path), items=n, items_reached=fig.items_reached, landed=fig.landed,
        rms_m=fig.rms_m, max_error_m=fig.max_error_m, sim_s=fig.sim_s, wall_s=float(wall),
        realtime_factor=float(fig.sim_s / wall) if wall > 0 else 0.0, output=str(out),
        startup_wall_s=float(startup), samples=fig.samples, steps=fig.steps, seed=int(seed), digest=fig.digest,
        record=path.name,
        environment={"estimator": estimator, "sensors": bool(sensors), "wind": wind},
    )
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    if plots:
        table = report.flight_table(record)
        report.write_flight_plots(table, report.tracking_error(table)[1], mission, out, mission_path.stem)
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
    from sitl.physics.disturbances import DISTURBANCE_NAMES  # here: the command line alone needs no numba

    p.add_argument("mission", metavar="MISSION", help="a .waypoints (QGC WPL 110) or .plan file")
    p.add_argument("--output", "-o", default=None, metavar="DIR",
                   help="output folder (default out/<mission name>)")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH", help="write the summary here too")
    p.add_argument("--speed", type=float, default=0.0,
                   help="simulator pacing: 0 = as fast as lockstep allows (default), 1 = real time")
    p.add_argument("--disturbance", choices=DISTURBANCE_NAMES, default=None,
                   help="external disturbance (default: the simulator's, none)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="controller of controller/scenarios/paper.toml (default: the controller process's, "
                        "wang_su_repaired)")
    p.add_argument("--timeout", type=float, default=900.0, metavar="S",
                   help="wall seconds the flight may take (default 900)")
    p.add_argument("--record-format", choices=("parquet", "csv"), default="parquet",
                   help="the full-rate record: record.parquet (default) or record.csv")
    p.add_argument("--ulog-full-rate", action="store_true",
                   help="flight.ulg with every topic every control step (500 Hz), not at PX4's logging intervals")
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
    res = fly_mission(path, out, timeout=args.timeout, speed=args.speed, disturbance=args.disturbance,
              controller=args.controller, seed=args.seed, record_format=args.record_format,
              progress=not args.no_progress, plots=not args.no_plots,
              estimator=args.estimator, sensors=not args.no_sensors, wind=args.wind, gains=args.gains,
              ulog_full_rate=args.ulog_full_rate)
    rms = ", ".join(f"{v:.4f}" for v in res.rms_m)
    print(f"{'landed' if res.landed else 'NOT landed'}: {res.items_reached}/{res.items} items reached; "
          f"RMS tracking error [north, east, down] = [{rms}] m, max {res.max_error_m:.4f} m; "
          f"{res.sim_s:.1f} s simulated in {res.wall_s:.1f} s ({res.realtime_factor:.1f}x real time)")
    print(f"wrote {out}/: {res.record}, flight.ulg, gcs.tlog, vehicle.tlog, summary.json"
          + ("" if args.no_plots else ", path.png, errors.png, eso.png") + f", logs/; record {res.digest}")
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(res.summary(), indent=2) + "\n")
    return 0 if res.landed and res.items_reached == res.items else 1


if __name__ == "__main__":
    sys.exit(main())
