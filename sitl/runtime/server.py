"""``python -m sitl``: the simulator process's command line.

Builds the plant (:func:`sitl.physics.factory.build_plant`) and the
environment (:mod:`sitl.runtime.environment`) from the arguments, opens the
zenoh session and runs :class:`sitl.runtime.node.SimServer` until the
duration is flown or SIGTERM. ``--record`` writes every control period
(Parquet, or CSV for a ``.csv`` path); ``--paused`` starts with the clock
standing at the first state; ``--seed`` is the seed every random draw of the
simulator comes from.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from controller.transport.affinity import add_cpu_argument, pin
from controller.transport.bus import add_bus_arguments, bus_config_from_args, open_session
from controller.transport.keys import Keys
from controller.transport.lifeline import watch_parent
from sitl.physics.disturbances import DISTURBANCE_NAMES
from sitl.physics.factory import build_plant
from sitl.runtime.environment import add_environment_arguments, environment_from_args
from sitl.runtime.lockstep import LockstepConfig
from sitl.runtime.node import SimServer

__all__ = ["build_parser", "main"]


def build_parser(prog: str = "python -m sitl") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="The simulator: plant, actuators, disturbances and the clock, in lockstep with "
                    "a controller process over zenoh.",
    )
    p.add_argument("--vehicle", default="1", metavar="ID", help="vehicle id: key prefix vtol/ID/ (default 1)")
    p.add_argument("--scenario", default=None, metavar="NAME|FILE",
                   help="scenario TOML (shipped name such as 'paper', or a path): vehicle, initial state, "
                        "disturbance, ground, time steps, duration")
    p.add_argument("--speed", type=float, default=1.0,
                   help="pacing: 0 = as fast as lockstep allows, 1 = wall clock (default), s = s x wall clock")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds to run, then exit (default: the scenario's, or forever)")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="write every control period (state sent, command applied) here: Parquet, or CSV for "
                        "a .csv path")
    p.add_argument("--paused", action="store_true",
                   help="start with the clock standing at the first state; it runs on clock requests "
                        "(vtol/ID/clock) only")
    p.add_argument("--reply-timeout", type=float, default=0.25, metavar="S",
                   help="wall seconds without a reply before the vehicle is held (default 0.25)")
    p.add_argument("--receive", choices=("recv", "queue"), default="recv", help=argparse.SUPPRESS)
    p.add_argument("--spin-us", type=float, default=1000.0, metavar="US",
                   help="poll for the controller's reply this long before sleeping (default 1000; 0: sleep)")
    add_cpu_argument(p)
    g = p.add_argument_group("without --scenario")
    g.add_argument("--disturbance", choices=DISTURBANCE_NAMES, default="none",
                   help="external disturbance (default none)")
    g.add_argument("--no-ground", action="store_true", help="free flight, no ground plane (starts hovering)")
    g.add_argument("--plant-dt", type=float, default=0.001, metavar="S", help="RK4 step (default 0.001)")
    g.add_argument("--control-dt", type=float, default=0.002, metavar="S", help="control period (default 0.002)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings on stderr")
    add_environment_arguments(p)
    add_bus_arguments(p)
    return p


def main(argv: list[str] | None = None, prog: str = "python -m sitl") -> int:
    args = build_parser(prog).parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(levelname)s: %(message)s")
    lifeline = watch_parent()  # a stack's child: end with the launcher
    try:
        keys = Keys(args.vehicle)
        env = environment_from_args(args)
        if args.scenario:
            from controller.scenario import load_scenario

            scenario = load_scenario(args.scenario)
            plant = build_plant(scenario, seed=args.seed, **env.plant_options)
            control_dt = scenario.control_dt
            duration = scenario.duration if args.duration is None else args.duration
        else:
            plant = build_plant(disturbance=args.disturbance, ground=not args.no_ground, plant_dt=args.plant_dt,
                                seed=args.seed, **env.plant_options)
            control_dt = args.control_dt
            duration = args.duration
        plant = env.world(plant)
        config = LockstepConfig(control_dt=control_dt, speed=args.speed, reply_timeout=args.reply_timeout)
        bus = bus_config_from_args(args, role="sim")
        session = open_session(bus)
        pin(args.cpu)  # after the session: zenoh's threads keep every core (controller.transport.affinity)
    except (ValueError, FileNotFoundError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # zenoh refuses an endpoint or a config
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        server = SimServer(session, keys, plant, config, record=args.record, receive=args.receive,
                           quiet=args.quiet, spin=args.spin_us * 1e-6, paused=args.paused, seed=args.seed)
    except Exception as exc:  # the record cannot be written
        session.close()
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        ep = ", ".join(bus.listen) or "(config file)"
        print(f"sim[{keys.vehicle}]: listening on {ep}; speed {args.speed:g}; "
              f"duration {'forever' if duration is None else f'{duration:g} s'}", file=sys.stderr, flush=True)

    result: dict = {}

    def work() -> None:
        try:
            result["steps"] = server.run(duration)
        except BaseException as exc:  # report, then let main exit
            result["error"] = exc
        finally:
            finished.set()

    finished = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: server.stop())
    if lifeline is not None:
        lifeline.on_orphan = server.stop
    worker = threading.Thread(target=work, name="lockstep", daemon=True)
    worker.start()
    try:
        while not finished.wait(0.5):
            pass
    except KeyboardInterrupt:
        server.stop()
        finished.wait(2.0)
    finally:
        server.close()
        session.close()
    if "error" in result:
        print(f"{prog}: error: {result['error']!r}", file=sys.stderr)
        return 1
    return 0
