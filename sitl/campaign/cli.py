"""``vtol-sitl campaign SPEC``: fly every controller over the sampled cases of a spec and report.

The spec is read and checked before anything runs (a bad field: one line
naming it, exit status 2). The flights go to Dask: a ``LocalCluster`` of
``--workers`` processes on 127.0.0.1 (default one per core), an existing scheduler
(``--scheduler tcp://HOST:PORT``; unreachable: one line within
``--connect-timeout`` s, exit 2), or ``--serial`` (a plain loop, no Dask).
Rows go to ``OUT/rows/*.parquet`` as flights finish; rerunning the same
command resumes (rows present are skipped), ``--fresh`` starts over. At the
end: ``OUT/results.parquet`` (the table, plan order), ``OUT/summary.md`` and
the plots, and the summary printed. Ctrl-C or SIGTERM: the finished rows are
written, exit status 130. One campaign writes a folder at a time: a second
one on the same ``OUT`` is refused (exit 2) with the first one's pid.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def build_parser(prog: str = "vtol-sitl campaign") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog, description="Monte-Carlo campaign: every controller of a spec over its sampled cases "
                               "(paired), on Dask; Parquet rows, a Markdown summary and plots.")
    p.add_argument("spec", metavar="SPEC", help="campaign spec TOML (see campaigns/README.md)")
    p.add_argument("--out", default=None, metavar="DIR", help="results folder (default out/campaign/NAME)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of a local Dask cluster on 127.0.0.1 (default: one per core, "
                            f"{os.cpu_count() or 1} here)")
    where.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (its workers must import this code)")
    where.add_argument("--serial", action="store_true", help="no Dask: fly in a plain loop in this process")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="give up on --scheduler after S seconds (default 5)")
    p.add_argument("--cases", type=int, default=None, metavar="N", help="only the first N cases of the design")
    p.add_argument("--controllers", default=None, metavar="A,B", help="only these controllers of the spec")
    p.add_argument("--stack", action="store_true",
                   help="fly each task through the three processes (sim, controller, link) instead of in process")
    p.add_argument("--gains", default=None, metavar="FILE",
                   help="a gains file (vtol-sitl tune writes one) over the gains of the controllers it names")
    p.add_argument("--fresh", action="store_true", help="delete the rows already in OUT first (default: resume)")
    p.add_argument("--report-only", action="store_true", help="fly nothing: report the rows already in OUT")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    return p


def _fail(text: str) -> int:
    print(f"campaign: {text}", file=sys.stderr)
    return EXIT_USER_ERROR


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def write_report(spec, store, tasks, out: Path, stats: dict, plots: bool = True) -> str:
    """Write ``results.parquet``, ``summary.md`` and the plots; returns the printed summary."""
    from sitl.campaign import report as rp
    from sitl.campaign.results import table_columns

    keys = [t["key"] for t in tasks]
    store.write_table(keys)
    cols = table_columns(store.table(keys))
    ctrls = list(dict.fromkeys(t["controller"] for t in tasks))
    from controller.scenario import scenario_from_dict

    sc = scenario_from_dict(spec.scenario_doc, spec.scenario_source)
    labels = {c.name: c.label for c in sc.controllers}
    if not cols:
        return "no rows yet"
    summary = rp.summarize(cols, ctrls)
    sens = rp.sensitivity(cols, ctrls, spec.sampled_inputs)
    names = []
    if plots:
        from sitl.campaign.plots import write_campaign_plots

        names = write_campaign_plots(out, cols, ctrls, sens, labels)
    axes = rp.per_axis(cols, ctrls)
    (out / "summary.md").write_text(rp.summary_markdown(spec, summary, sens, labels, stats, names, axes))
    text = rp.text_table(summary, labels)
    rank = rp.ranking(sens)
    if rank:
        text += "\nmost influential inputs (mean |Spearman rho| with rms_w): " + ", ".join(
            f"{k} {v:.2f}" for k, v in rank[:4])
    return text


def _plan(args):
    """``(spec, controllers)`` from the command line, or the one line that says what is wrong."""
    from sitl.campaign.spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec, gains=args.gains)
    except SpecError as e:
        return str(e)
    if args.cases is not None and not 1 <= args.cases <= spec.cases:
        return f"--cases {args.cases}: between 1 and the spec's {spec.cases}"
    ctrls = list(spec.controllers)
    if args.controllers:
        ctrls = [c.strip() for c in args.controllers.split(",") if c.strip()]
        bad = [c for c in ctrls if c not in spec.controllers]
        if bad or not ctrls:
            return f"--controllers: {bad[0] if bad else '(none)'} is not in the spec ({', '.join(spec.controllers)})"
    if args.workers is None:
        args.workers = os.cpu_count() or 1
    if not args.serial and args.scheduler is None and args.workers < 1:
        return f"--workers {args.workers}: at least 1"
    if not args.connect_timeout > 0:
        return "--connect-timeout must be positive"
    return spec, ctrls


def main(argv: list[str] | None = None, prog: str = "vtol-sitl campaign") -> int:
    args = build_parser(prog).parse_args(argv)
    plan = _plan(args)
    if isinstance(plan, str):
        return _fail(plan)
    spec, ctrls = plan

    from sitl.campaign.results import ResultStore, StoreBusy
    from sitl.campaign.task import make_tasks

    out = Path(args.out) if args.out else Path("out") / "campaign" / spec.name
    tasks = make_tasks(spec, args.cases, ctrls, "stack" if args.stack else "inprocess")
    store = ResultStore(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return _fail(f"--out {out}: {e.strerror or e}")
    try:
        with contextlib.nullcontext() if args.report_only else store.lock():
            return _run(args, spec, ctrls, tasks, store, out)
    except StoreBusy as e:
        return _fail(str(e))


def _run(args, spec, ctrls, tasks, store, out) -> int:
    """Fly what is missing (this process the folder's only writer), then report."""
    from sitl.campaign.runner import SchedulerUnreachable, local_client, remote_client, run_campaign

    if args.fresh and store.rows_dir.exists():
        shutil.rmtree(store.rows_dir)
    n_cases = len({t["case"] for t in tasks})
    (out / "campaign.json").write_text(json.dumps({
        "spec": spec.source, "name": spec.name, "scenario": spec.scenario_source, "cases": n_cases,
        "controllers": ctrls, "design": spec.design, "seed": spec.seed, "duration_s": spec.duration,
        "rms_window_start_s": spec.rms_window_start, "mode": tasks[0]["mode"], "rows": len(tasks),
        **({"environment": dict(spec.environment)} if spec.environment else {}),
        **({"gains": str(args.gains)} if args.gains else {}),
    }, indent=2) + "\n")
    stats = {"cases": n_cases, "flown": 0, "skipped": 0, "elapsed": 0.0}
    done = {t["key"] for t in tasks} <= store.keys()
    if done and not args.report_only:
        stats["skipped"] = len(tasks)
        print(f"campaign {spec.name}: all {len(tasks)} rows already in {out}", flush=True)
    if not (args.report_only or done):
        client = None
        previous = signal.signal(signal.SIGTERM, _sigterm)
        previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with it ignored (&)
        try:
            if args.scheduler:
                client = remote_client(args.scheduler, args.connect_timeout)
                if not client.scheduler_info()["workers"]:
                    print(f"campaign: the scheduler at {args.scheduler} has no workers yet: the flights wait for them",
                          file=sys.stderr, flush=True)
            elif not args.serial:
                client = local_client(args.workers)
            where = ("a plain loop" if client is None else
                     f"Dask at {client.scheduler.address} ({len(client.scheduler_info()['workers'])} workers)")
            print(f"campaign {spec.name}: {n_cases} cases x {len(ctrls)} controllers = {len(tasks)} flights of "
                  f"{spec.duration:g} s ({tasks[0]['mode']}), on {where}; rows in {out}", flush=True)
            rs = run_campaign(tasks, store, client, batch=spec.batch, flush_seconds=spec.flush_seconds)
            stats.update(flown=rs.done, skipped=rs.skipped, elapsed=rs.elapsed)
        except SchedulerUnreachable as e:
            return _fail(str(e))
        except KeyboardInterrupt:
            have = len(store.keys() & {t["key"] for t in tasks})
            print(f"campaign: interrupted: {have} of {len(tasks)} rows in {out}; run the same command again to resume",
                  file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        finally:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second Ctrl-C or SIGTERM must not cut the close short
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            if client is not None:
                cluster = client.cluster
                client.close()
                if cluster is not None:
                    cluster.close()
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        store.compact()
    print(write_report(spec, store, tasks, out, stats, plots=not args.no_plots))
    print(f"wrote {out / 'results.parquet'}, {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
