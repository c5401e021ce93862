"""The ``vtol-sitl`` command: missions, the paper scenario, a live stack, a headless flight.

Subcommands (each imports what it needs only when it runs, so ``--help`` is quick):

- ``vtol-sitl mission spiral ...``  write the paper's spiral as a mission (:mod:`link.spiral_mission`)
- ``vtol-sitl paper ...``           the paper's Section VI scenario (:mod:`sitl.paper`)
- ``vtol-sitl campaign SPEC ...``   a Monte-Carlo campaign over sampled cases, on Dask (:mod:`sitl.campaign`)
- ``vtol-sitl tune SPEC ...``       tune controller parameters over a campaign's envelope, Optuna on Dask (:mod:`sitl.tune`)
- ``vtol-sitl up ...``              simulator + controller + MAVLink adapter in real time (:mod:`sitl.runtime.launcher`)
- ``vtol-sitl fly MISSION ...``     upload and fly a mission headless, in lockstep (:mod:`sitl.fly`)
- ``vtol-sitl log FILE.ulg``        summarise a PX4 ULog flight log (:mod:`sitl.logs`)

Errors a user can cause (a missing or bad mission file, a port in use, an
unreachable zenoh endpoint, a process that would not start) end with one line
``vtol-sitl: error: ...`` and exit status 2, not a traceback.
"""

from __future__ import annotations

import argparse
import errno
import sys

__all__ = ["main", "build_parser", "user_error_text"]

PROG = "vtol-sitl"
EXIT_USER_ERROR = 2


def _forward(module: str, prog: str):
    """A subcommand whose arguments are parsed by ``module.main(argv)``."""

    def run(argv: list[str]) -> int:
        import importlib

        import inspect

        main = importlib.import_module(module).main
        if "prog" in inspect.signature(main).parameters:
            return main(argv, prog=prog) or 0
        return main(argv) or 0

    return run


#: Subcommands that parse their own arguments: (words) -> (runner, one-line help).
FORWARDED = {
    ("mission", "spiral"): (_forward("link.spiral_mission", f"{PROG} mission spiral"),
                            "write the paper's spiral (eq. 58) as .waypoints/.plan missions"),
    ("paper",): (_forward("sitl.paper", f"{PROG} paper"),
                 "run the paper's Section VI scenario (spiral under disturbance)"),
    ("campaign",): (_forward("sitl.campaign.cli", f"{PROG} campaign"),
                    "fly every controller over the sampled cases of a campaign spec, on Dask"),
    ("tune",): (_forward("sitl.tune.cli", f"{PROG} tune"),
                "tune controller parameters over a campaign spec's envelope (Optuna), on Dask"),
    ("up",): (_forward("sitl.runtime.launcher", f"{PROG} up"),
              "start simulator, controller and MAVLink adapter in real time for ground stations"),
    ("fly",): (_forward("sitl.fly", f"{PROG} fly"),
               "fly a mission headless in lockstep and report the tracking error"),
    ("log",): (_forward("sitl.logs", f"{PROG} log"),
               "summarise a PX4 ULog flight log: duration, modes, tracking error, failsafes"),
}


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser (help only: each subcommand parses its own arguments)."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Software-in-the-loop bridge: MAVLink ground tools fly the Wang & Su (2015) "
                    "disturbance-rejection VTOL controller.",
        epilog=f"Run '{PROG} COMMAND --help' for a command's options.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    mission = sub.add_parser("mission", help="write mission files")
    msub = mission.add_subparsers(dest="kind", metavar="KIND")
    msub.add_parser("spiral", help=FORWARDED[("mission", "spiral")][1], add_help=False)
    for words, (_, text) in FORWARDED.items():
        if len(words) == 1:
            sub.add_parser(words[0], help=text, add_help=False)
    return p


def user_error_text(exc: BaseException) -> str | None:
    """The one line to show for an error a user can cause, or None for a bug (traceback)."""
    names = {cls.__name__ for cls in type(exc).__mro__}
    if names & {"MissionFileError", "LaunchError", "FlightError", "VehicleError", "WireError", "ZError", "StateDirError",
                 "SigningKeyError", "ULogReadError", "HomeError"}:
        return str(exc)
    if isinstance(exc, FileNotFoundError):
        return f"{exc.filename or exc}: no such file or directory"
    if isinstance(exc, (IsADirectoryError, NotADirectoryError, PermissionError)):
        return f"{exc.filename or ''}: {exc.strerror}".lstrip(": ")
    if isinstance(exc, OSError) and exc.errno in (errno.EADDRINUSE, errno.EADDRNOTAVAIL):
        return f"{exc.strerror} (a port is in use or the address is not on this machine)"
    return None


def _dispatch(argv: list[str]) -> int:
    for words, (run, _) in FORWARDED.items():
        if tuple(argv[: len(words)]) == words:
            return run(argv[len(words):])
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USER_ERROR
    # "mission" without a kind is the only other path that parses.
    parser.error(f"{args.command}: say which, e.g. '{PROG} mission spiral --help'")


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point (``vtol-sitl = "sitl.cli:main"``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return _dispatch(argv)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - known user errors get one line, the rest a traceback
        text = user_error_text(exc)
        if text is None:
            raise
        print(f"{PROG}: error: {text}", file=sys.stderr)
        return EXIT_USER_ERROR


if __name__ == "__main__":
    sys.exit(main())
