"""``python -m link``: the vehicle's MAVLink endpoint.

Examples::

    python -m link
        # zenoh: connects to the simulator (tcp/127.0.0.1:7447) and the controller
        # (tcp/127.0.0.1:7448), the default topology of controller.transport.bus;
        # MAVLink: sends to a ground station on udp 127.0.0.1:14550 (QGroundControl,
        # MAVProxy --master=udpin:127.0.0.1:14550) and answers anyone who talks to it
    python -m link --listen-port 14540 ...
        # waits on udp 127.0.0.1:14540 (MAVSDK udpout://127.0.0.1:14540,
        # mavutil udpout:127.0.0.1:14540)

Exit status: 0 on SIGINT/SIGTERM, 2 on a bad argument (one line on stderr), 3 when the
simulator went away and ``--on-sim-loss exit`` was given.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from controller.transport.bus import add_bus_arguments, bus_config_from_args
from link.adapter import Adapter
from link.config import ConfigError, Endpoint, LinkConfig, parse_hostport
from controller.model.home import DEFAULT_HOME
from link.geodesy import Home
from link.signing import SigningKeyError, load_signing_key

__all__ = ["main", "build_parser", "config_from_args"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m link", description="MAVLink endpoint of a simulated vehicle")
    g = p.add_argument_group("MAVLink")
    g.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="URL",
                   help="udpout:HOST:PORT sends there and answers whoever talks to it (default "
                        "%(default)s); udpin:HOST:PORT listens there and answers peers")
    g.add_argument("--listen-port", type=int, default=None, metavar="PORT",
                   help="shorthand for --mavlink udpin:BIND:PORT")
    g.add_argument("--out", action="append", default=[], metavar="HOST:PORT",
                   help="also send to this UDP endpoint (repeatable)")
    g.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="local address to bind (default loopback; 0.0.0.0 exposes the vehicle to the network)")
    g.add_argument("--bind-port", type=int, default=0, metavar="PORT", help="local port in udpout mode")
    g.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    g.add_argument("--compid", type=int, default=1, help="MAVLink component id (default 1, AUTOPILOT1)")
    g.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing: file with a passphrase (key = sha256, as MAVProxy's "
                        "'signing setup'), 64 hex digits or 32 raw bytes; everything sent is signed, and unsigned, "
                        "badly signed, replayed or too old input is refused; the signing clock and stream table are "
                        "kept in --state-dir (default: the --tlog's folder, else the per-user state folder)")
    g.add_argument("--tlog", default=None, metavar="PATH", help="record every frame in and out to this .tlog")
    g.add_argument("--tlog-max-mb", type=float, default=512.0, help="stop recording past this size")
    v = p.add_argument_group("vehicle")
    v.add_argument("--vehicle", default="1", help="vehicle id: zenoh keys vtol/<id>/... (default 1)")
    v.add_argument("--home", default=",".join(str(x) for x in DEFAULT_HOME), metavar="LAT,LON,ALT",
                   help="home (origin of the simulation's NED frame), degrees and m AMSL (default %(default)s)")
    v.add_argument("--cruise-speed", type=float, default=0.0,
                   help="m/s, mission speed before a DO_CHANGE_SPEED (default 0: the controller's MPC_XY_CRUISE)")
    v.add_argument("--thrust-max", type=float, default=100.0, help="N, for the VFR_HUD throttle percentage")
    v.add_argument("--request-timeout", type=float, default=2.0, help="s, a controller request's timeout")
    v.add_argument("--mission-store", default=None, metavar="PATH",
                   help="file keeping the accepted mission across adapter restarts (default: "
                        "vtol-link-<vehicle>-<sysid>.json in the temp folder; 'none': off)")
    v.add_argument("--on-sim-loss", choices=("wait", "exit"), default="wait",
                   help="when the simulator goes away: wait for it to come back (default), or say so "
                        "(STATUSTEXT) and exit with status 3")
    v.add_argument("--mode-statustext", action="store_true",
                   help="also STATUSTEXT every mode change seen in the status (the controller's own "
                        "'mode ...' events already say so)")
    add_bus_arguments(p)
    p.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    return p


def config_from_args(args: argparse.Namespace) -> LinkConfig:
    try:
        home = Home.parse(args.home)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    if args.listen_port is not None:
        endpoint = Endpoint("udpin", args.bind, args.listen_port)
    else:
        endpoint = Endpoint.parse(args.mavlink)
    for name in ("sysid", "compid"):
        if not 1 <= getattr(args, name) <= 255:
            raise ConfigError(f"--{name} must be 1..255")
    if not args.cruise_speed >= 0 or not args.thrust_max > 0:
        raise ConfigError("--cruise-speed must be >= 0, --thrust-max positive")
    if args.mission_store is None:
        import tempfile
        from pathlib import Path

        store = str(Path(tempfile.gettempdir()) / f"vtol-link-{args.vehicle}-{args.sysid}.json")
    else:
        store = None if args.mission_store.lower() == "none" else args.mission_store
    signing_key = _signing_key(args.signing_key)
    return LinkConfig(
        signing_state=_signing_state(args) if signing_key is not None else None,
        mission_store=store,
        mavlink=endpoint,
        outs=tuple(parse_hostport(o.split(":", 1)[1] if o.startswith(("udp:", "udpout:")) else o, "--out")
                   for o in args.out),
        bind=args.bind,
        bind_port=args.bind_port,
        sysid=args.sysid,
        compid=args.compid,
        vehicle=args.vehicle,
        home=home,
        tlog=args.tlog,
        tlog_max_bytes=int(args.tlog_max_mb * 1024 * 1024),
        signing_key=signing_key,
        request_timeout=args.request_timeout,
        cruise_speed=args.cruise_speed,
        thrust_max=args.thrust_max,
        mode_statustext=args.mode_statustext,
        on_sim_loss=args.on_sim_loss,
    )


def _signing_state(args: argparse.Namespace) -> str:
    """The signing state file: in --state-dir, else beside the tlog, else in the per-user state folder.

    PX4 keeps its signing timestamp on the storage it logs to; the tlog's
    folder is this adapter's.
    """
    from pathlib import Path

    from controller.transport.statedir import default_state_dir
    from link.signing_state import state_file_name

    if args.state_dir:
        folder = Path(args.state_dir)
    elif args.tlog:
        folder = Path(args.tlog).absolute().parent
    else:
        folder = default_state_dir()
    return str(folder / state_file_name(args.vehicle, args.sysid))


def _signing_key(path: str | None) -> bytes | None:
    if not path:
        return None
    try:
        return load_signing_key(path)
    except SigningKeyError as exc:
        raise ConfigError(str(exc)) from exc


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level), format="link %(levelname)s %(message)s",
                        stream=sys.stderr)
    from controller.transport.lifeline import watch_parent

    lifeline = watch_parent()  # a stack's child: end with the launcher
    try:
        cfg = config_from_args(args)
        from controller.transport.keys import Keys
        from link.remote import Remote

        try:
            keys = Keys(cfg.vehicle)
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc
        try:
            bus = bus_config_from_args(args, "link")
        except OSError as exc:  # the credential: missing, unreadable, open to others
            raise ConfigError(str(exc)) from exc
        try:
            remote = Remote(bus, keys, request_timeout=cfg.request_timeout)
        except Exception as exc:  # zenoh: bad endpoint, port in use, bad config file
            raise ConfigError(f"zenoh: {exc}") from exc
        try:
            adapter = Adapter(cfg, remote)
        except BaseException:
            remote.close()
            raise
    except (ConfigError, FileNotFoundError) as exc:
        print(f"link: {exc}", file=sys.stderr)
        return 2

    def stop(signum, frame) -> None:
        adapter.stop()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    if lifeline is not None:
        lifeline.on_orphan = adapter.stop
    host, port = adapter.local_address
    print(f"link: MAVLink system {cfg.sysid} on udp {host}:{port}"
          + (f", sending to {', '.join(f'{h}:{p}' for h, p in adapter.targets)}" if adapter.targets else ""),
          file=sys.stderr, flush=True)
    try:
        adapter.run()
    finally:
        adapter.close()
    return adapter.exit_code


if __name__ == "__main__":
    sys.exit(main())
