"""``python -m controller``: the controller process (see :mod:`controller.transport.node` and :func:`main`)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

import numpy as np

from controller.estimation.base import DEFAULT_ESTIMATOR, ESTIMATORS, needs_sensors
from controller.model.home import DEFAULT_HOME_TEXT
from controller.transport.affinity import add_cpu_argument, pin
from controller.transport.bus import add_bus_arguments, bus_config_from_args, open_session
from controller.transport.keys import Keys
from controller.transport.lifeline import watch_parent

log = logging.getLogger("controller")


def build_parser(prog: str = "python -m controller") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="The controller: subscribes to the simulator's state, replies with the command, "
                    "holds modes, mission and parameters (requests on vtol/ID/request).",
    )
    p.add_argument("--vehicle", default="1", metavar="ID", help="vehicle id: key prefix vtol/ID/ (default 1)")
    p.add_argument("--scenario", default=None, metavar="NAME|FILE",
                   help="fly the scenario's trajectory from the first state (Mode.TRACK), e.g. 'paper'; "
                        "without it the vehicle waits disarmed for commands")
    p.add_argument("--controller", default="wang_su_repaired", metavar="NAME",
                   help="a controller of the scenario file (default wang_su_repaired; see the "
                        "[[controllers]] of controller/scenarios/paper.toml)")
    p.add_argument("--gains", default=None, metavar="FILE",
                   help="a gains file (controller.gains_file; vtol-sitl tune writes one) over the scenario's gains")
    p.add_argument("--nominal-index", type=int, default=None, metavar="I",
                   help="which of the scenario's mass_ratios the nominal model uses (default: the ratio 1.0)")
    p.add_argument("--pilot", choices=("autopilot", "track"), default="autopilot",
                   help="autopilot (modes, missions, parameters; default) or track (the bare controller "
                        "on the scenario's trajectory, needs --scenario)")
    p.add_argument("--estimator", choices=ESTIMATORS, default=DEFAULT_ESTIMATOR,
                   help=f"what the laws fly on (default {DEFAULT_ESTIMATOR}): truth, the simulator's true state "
                        "(the paper's setting), or ekf, the error-state EKF on the simulated sensors (needs a "
                        "simulator with --sensors)")
    p.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                   help="home position (deg, deg, m AMSL) where the EKF predicts the magnetic field "
                        f"(default PX4's, {DEFAULT_HOME_TEXT}; the simulator's --home)")
    p.add_argument("--status-every", type=int, default=10, metavar="N",
                   help="publish a StatusMsg every N control steps (default 10)")
    p.add_argument("--status-max-hz", type=float, default=50.0, metavar="HZ",
                   help="...but at most this often in wall time (default 50; 0: no limit)")
    p.add_argument("--on-sim-loss", choices=("wait", "exit"), default="wait",
                   help="when the simulator's liveliness token goes away: wait for it to come back "
                        "(default), or exit with status 3")
    p.add_argument("--exit-on-sim-loss", dest="on_sim_loss", action="store_const", const="exit",
                   help="same as --on-sim-loss exit")
    p.add_argument("--receive", choices=("recv", "callback", "direct"), default="recv", help=argparse.SUPPRESS)
    p.add_argument("--spin-us", type=float, default=1000.0, metavar="US",
                   help="when states come faster than this, poll for the next one this long before "
                        "sleeping (default 1000; 0: always sleep)")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="keep the full-rate record (per step: mode, reference, ESO estimates) here: Parquet, or "
                        "CSV for a .csv path; written on exit")
    p.add_argument("--ulog", default=None, metavar="PATH",
                   help="write one PX4 ULog flight log of the whole run here (from the first state to the end)")
    p.add_argument("--log-dir", default=None, metavar="DIR",
                   help="write PX4's flight logs here as PX4's logger does: DIR/YYYY-MM-DD/HH_MM_SS.ulg, when "
                        "SDLOG_MODE says (by default one per armed flight); listed and served over MAVLink")
    p.add_argument("--ulog-full-rate", action="store_true",
                   help="log every topic every control step (500 Hz) instead of at PX4's logging intervals")
    p.add_argument("--utc-start", default="wall", metavar="ISO|wall",
                   help="UTC time of simulated time 0 in the logs (their names, GPS time): an ISO 8601 time, or "
                        "'wall' (default) for the wall clock when the controller starts")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings on stderr")
    add_cpu_argument(p)
    add_bus_arguments(p)
    return p


def make_pilot_factory(args):
    """A function building a fresh pilot for ``args`` (called twice: warm-up and the real one)."""
    from controller.scenario import load_scenario, make_controller, make_trajectory

    scenario = load_scenario(args.scenario or "paper")
    if args.gains:
        from controller.gains_file import apply_gains, read_gains_file

        scenario = apply_gains(scenario, read_gains_file(args.gains), args.gains)
    index = args.nominal_index
    if index is None:
        ratios = list(scenario.mass_ratios)
        index = ratios.index(1.0) if 1.0 in ratios else 0
    if not 0 <= index < len(scenario.mass_ratios):
        raise ValueError(f"--nominal-index {index}: the scenario has {len(scenario.mass_ratios)} ratios")
    scenario.controller(args.controller)  # KeyError early for an unknown name
    nominal = scenario.nominal(index)
    tracking = args.scenario is not None

    if args.pilot == "track":
        if not tracking:
            raise ValueError("--pilot track needs --scenario")
        from controller.autopilot.pilot import TrackPilot

        def factory():
            return TrackPilot(make_controller(scenario, args.controller, index), make_trajectory(scenario))
    else:
        from controller.autopilot.manager import Autopilot

        def factory():
            pilot = Autopilot(make_controller(scenario, args.controller, index), nominal)
            if tracking:
                pilot.track(make_trajectory(scenario))
            return pilot

    x0 = scenario.initial_state if tracking else np.zeros(16)
    return factory, scenario.t0 if tracking else 0.0, x0


def estimator_from_args(args):
    """The estimator of ``--estimator`` (``--home`` sets where the EKF predicts the magnetic field)."""
    from controller.estimation.base import make_estimator as make

    if not needs_sensors(args.estimator):
        return make(args.estimator)
    config = {}
    if args.home:
        try:
            lat, lon, _ = (float(a) for a in args.home.split(","))
        except ValueError:
            raise ValueError(f"--home {args.home!r}: expected LAT,LON,ALT") from None
        config = {"home_lat": lat, "home_lon": lon}
    return make(args.estimator, **config)


def flight_log_config(args):
    """The :class:`~controller.flightlog.logger.LoggerConfig` of ``--ulog``, ``--log-dir`` ... (None: no logs)."""
    from pathlib import Path

    from controller.flightlog.logger import LoggerConfig, utc_from_text
    from controller.model.home import DEFAULT_HOME

    if args.ulog is None and args.log_dir is None:
        return None
    if args.utc_start == "wall":
        import time

        utc = int(time.time() * 1e6)
    else:
        utc = utc_from_text(args.utc_start)
    home = DEFAULT_HOME
    if args.home:
        try:
            home = tuple(float(a) for a in args.home.split(","))
        except ValueError:
            raise ValueError(f"--home {args.home!r}: expected LAT,LON,ALT") from None
        if len(home) != 3:
            raise ValueError(f"--home {args.home!r}: expected LAT,LON,ALT")
    return LoggerConfig(flight_path=Path(args.ulog) if args.ulog else None,
                        log_dir=Path(args.log_dir) if args.log_dir else None, utc_start_us=utc,
                        full_rate=args.ulog_full_rate, law=args.controller, estimator=args.estimator, home=home,
                        profile=os.environ.get("VTOL_ULOG_PROFILE") == "1")  # benchmarks/bench_ulog.py


def warm_up(factory, t0: float, x0: np.ndarray, estimator=None) -> None:
    """Compile (or load from the numba cache) every kernel on a throwaway pilot (and estimator).

    An Autopilot on the ground also plans and flies a takeoff and a short
    mission of spline waypoints, so that the first request of a ground station
    on a fresh install does not wait for numba (seconds: longer than the
    adapter waits for an answer).
    """
    p = factory()
    p.reset(t0, x0)
    p.step(0, t0, x0, False)
    p.status(0, t0)
    if hasattr(p, "handle_mission") and not np.any(x0[:3]):
        _warm_up_planning(factory(), t0, x0)
    if estimator is not None:
        from controller.model.measurements import empty_measurements

        estimator.reset(t0, x0)
        estimator.update(t0, x0, empty_measurements())


def _warm_up_planning(p, t0: float, x0: np.ndarray) -> None:
    from controller.model.enums import Command, ItemKind
    from controller.transport import wire

    dt = 0.002
    seq = 1
    p.reset(t0, x0)
    p.step(0, t0, x0, True)  # on the ground at home

    def fly(n: int) -> None:
        nonlocal seq
        for _ in range(n):
            t = t0 + seq * dt
            p.step(seq, t, x0, True)
            p.prepare(t + dt)
            seq += 1

    try:
        p.handle_command(wire.CommandRequest(Command.ARM))
        p.handle_command(wire.CommandRequest(Command.TAKEOFF, p1=2.0))
        fly(3)
        p.handle_command(wire.CommandRequest(Command.LAND))
        fly(3)
        items = (wire.MissionItem(ItemKind.TAKEOFF, 0, (0.0, 0.0, -2.0)),
                 wire.MissionItem(ItemKind.SPLINE_WAYPOINT, 1, (1.0, 0.0, -2.0)),
                 wire.MissionItem(ItemKind.SPLINE_WAYPOINT, 2, (2.0, 1.0, -2.5)),
                 wire.MissionItem(ItemKind.WAYPOINT, 3, (2.0, 2.0, -2.0)),
                 wire.MissionItem(ItemKind.LAND, 4, (2.0, 2.0, 0.0)))
        p.handle_mission(wire.MissionRequest(1, items, cruise_speed=1.0))
        p.handle_command(wire.CommandRequest(Command.MISSION_START, p1=0.0))
        fly(3)
    except Exception:  # a warm-up only: whatever it did not reach compiles on first use
        log.debug("warm-up of the planners stopped", exc_info=True)


def main(argv: list[str] | None = None, prog: str = "python -m controller") -> int:
    args = build_parser(prog).parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(levelname)s: %(message)s")
    lifeline = watch_parent()  # a stack's child: end with the launcher
    from controller.transport.node import ControllerNode

    try:
        keys = Keys(args.vehicle)
        factory, t0, x0 = make_pilot_factory(args)
        warm_up(factory, t0, x0, estimator_from_args(args))
        pilot = factory()
        estimator = estimator_from_args(args)
        logs = flight_log_config(args)
        bus = bus_config_from_args(args, role="controller")
        session = open_session(bus)
        pin(args.cpu)  # after the session: zenoh's threads keep every core (controller.transport.affinity)
    except (ValueError, KeyError, FileNotFoundError, OSError, ImportError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # zenoh refuses an endpoint or a config
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2

    stop = threading.Event()
    code = {"rc": 0}

    def on_sim(present: bool) -> None:
        if not present and args.on_sim_loss == "exit":
            print(f"{prog}: simulator lost: exiting (--on-sim-loss exit)", file=sys.stderr, flush=True)
            code["rc"] = 3
            stop.set()

    try:
        node = ControllerNode(session, keys, pilot, status_every=args.status_every,
                              status_max_hz=args.status_max_hz, on_sim_change=on_sim, receive=args.receive,
                              spin=args.spin_us * 1e-6, record=args.record, estimator=estimator,
                              flight_log=logs)
    except Exception as exc:  # the record cannot be written
        session.close()
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if lifeline is not None:
        lifeline.on_orphan = stop.set
    node.start()
    if not args.quiet:
        ep = ", ".join(bus.connect) or "(config file)"
        print(f"controller[{keys.vehicle}]: ready ({args.pilot}, {args.controller}, estimator {args.estimator}); "
              f"connecting to {ep}",
              file=sys.stderr, flush=True)
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        # zenoh's teardown can block while it retries a dead peer's endpoint: exit regardless after 5 s.
        watchdog = threading.Timer(5.0, os._exit, args=(code["rc"],))
        watchdog.daemon = True
        watchdog.start()
        node.close()
        session.close()
    return code["rc"]


if __name__ == "__main__":
    sys.exit(main())
