"""``vtol-sitl tune SPEC``: search controller parameters over a campaign's envelope with Optuna, on Dask.

The spec is read and checked before anything runs (a bad field: one line
naming it, exit status 2). The flights go to Dask as a campaign's do: a
``LocalCluster`` of ``--workers`` processes on 127.0.0.1 (default one per
core), an existing scheduler (``--scheduler tcp://HOST:PORT``), or
``--serial``. Everything goes to ``--output`` (default ``out/tune/NAME``):
the study's journal (``study.journal``), the flights' rows (``rows/``), and
at the end ``trials.parquet``, ``gains.toml``, ``tune.json``, ``pareto.png``,
``importance.png``. Ctrl-C or SIGTERM: the finished flights are kept, exit
status 130; ``--resume`` goes on with the study (no trial lost, none flown
twice). A folder holding a study is refused without ``--resume``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import sys
import time
from pathlib import Path

__all__ = ["main", "build_parser"]

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def build_parser(prog: str = "vtol-sitl tune") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog, description="Tune controller parameters over a campaign spec's envelope (Optuna; the flights "
                               "on Dask): a trials table, the Pareto front, the best gains as a gains file.")
    p.add_argument("spec", metavar="SPEC", help="tune spec TOML (a campaign spec with a [tune] table; docs/tuning.md)")
    p.add_argument("--trials", type=int, default=None, metavar="N", help="trials in all (default: the spec's)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help=f"worker processes of a local Dask cluster on 127.0.0.1 (default one per core, "
                            f"{os.cpu_count() or 1} here)")
    where.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (its workers must import this code)")
    where.add_argument("--serial", action="store_true", help="no Dask: fly in a plain loop in this process")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="give up on --scheduler after S seconds (default 5)")
    p.add_argument("--resume", action="store_true", help="go on with the study already in --output")
    p.add_argument("--output", default=None, metavar="DIR", help="output folder (default out/tune/NAME)")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    return p


def _fail(text: str) -> int:
    print(f"tune: {text}", file=sys.stderr)
    return EXIT_USER_ERROR


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def _client(args):
    from sitl.campaign.runner import local_client, remote_client

    if args.scheduler:
        client = remote_client(args.scheduler, args.connect_timeout)
        if not client.scheduler_info()["workers"]:
            print(f"tune: the scheduler at {args.scheduler} has no workers yet: the flights wait for them",
                  file=sys.stderr, flush=True)
        return client
    if args.serial:
        return None
    return local_client(args.workers or os.cpu_count() or 1)


def _close(client) -> None:
    if client is not None:
        cluster = client.cluster
        client.close()
        if cluster is not None:
            cluster.close()


def main(argv: list[str] | None = None, prog: str = "vtol-sitl tune") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(prog).parse_args(argv)
    from sitl.campaign.spec import SpecError
    from sitl.tune.spec import load_tune_spec

    try:
        tspec = load_tune_spec(args.spec)
    except SpecError as e:
        return _fail(str(e))
    if args.trials is not None and args.trials < 1:
        return _fail(f"--trials {args.trials}: at least 1")
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers {args.workers}: at least 1")
    if not args.connect_timeout > 0:
        return _fail("--connect-timeout must be positive")
    out = Path(args.output) if args.output else Path("out") / "tune" / tspec.name
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return _fail(f"--output {out}: {e.strerror or e}")
    from sitl.campaign.results import ResultStore, StoreBusy

    store = ResultStore(out)
    try:
        with store.lock():
            return _run(args, tspec, store, out, argv)
    except StoreBusy as e:
        return _fail(str(e))


def _run(args, tspec, store, out: Path, argv: list[str]) -> int:
    from sitl.campaign.runner import SchedulerUnreachable
    from sitl.tune.driver import run_study
    from sitl.tune.outputs import trial_records, write_outputs
    from sitl.tune.study import StudyMismatch, open_study

    try:
        study = open_study(tspec, out, args.resume)
    except StudyMismatch as e:
        return _fail(str(e))
    n_total = args.trials or tspec.trials
    wall0 = time.perf_counter()
    client = None
    previous = signal.signal(signal.SIGTERM, _sigterm)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with it ignored (&)
    try:
        client = _client(args)
        where = ("a plain loop" if client is None else
                 f"Dask at {client.scheduler.address} ({len(client.scheduler_info()['workers'])} workers)")
        c = tspec.campaign
        print(f"tune {tspec.name}: {n_total} trials of {c.cases} cases x {len(tspec.controllers)} controllers "
              f"({c.duration:g} s flights), {len(tspec.params)} parameters, objectives "
              f"{', '.join(o.name for o in tspec.objectives)}; {tspec.parallel} trials at a time on {where}; "
              f"study in {out}", flush=True)
        run = run_study(tspec, study, store, client, trials=n_total, say=lambda s: print(s, flush=True))
    except SchedulerUnreachable as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        done = sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished())
        print(f"tune: interrupted: {done} of {n_total} trials finished in {out}; run the same command with "
              "--resume to go on", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second Ctrl-C or SIGTERM must not cut the close short
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _close(client)
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
    store.compact()
    wall = time.perf_counter() - wall0
    summary = write_outputs(study, tspec, out, wall_s=wall, command=shlex.join(["vtol-sitl", "tune"] + argv),
                            told=len(run.told), flown=run.flown)
    names = []
    if not args.no_plots:
        from sitl.tune.plots import write_plots

        names = write_plots(study, tspec, out, trial_records(study, tspec), summary["chosen"])
    print(f"{summary['trials']} trials ({', '.join(f'{v} {k.lower()}' for k, v in summary['states'].items())}), "
          f"{summary['feasible']} feasible; this run: {len(run.told)} told, {run.flown} flights flown, "
          f"{run.reused} from the store, {wall:.1f} s wall")
    ch = summary["chosen"]
    if ch is None:
        print("no trial met the constraints: no gains file (see pareto.png)")
    else:
        print(f"chosen: trial {ch['number']}: " + ", ".join(f"{k} {v:.4g}" for k, v in ch["objectives"].items()))
        print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in ch["params"].items()))
    print(f"wrote {out / 'trials.parquet'}, {out / 'tune.json'}"
          + (f", {out / 'gains.toml'}" if ch else "") + "".join(f", {out / n}" for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
