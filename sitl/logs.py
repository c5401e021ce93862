"""``vtol-sitl log FILE.ulg``: what a flight log says, from the log alone.

Prints (or, with ``--json``, writes as JSON) the :class:`~sitl.report.LogFigures`
of a ULog (:func:`log_figures`): how long it ran; the modes flown, as PX4's
navigation states (``vehicle_status.nav_state``), with their times; the RMS
tracking error, the true position (``vehicle_local_position_groundtruth``;
the estimate, ``vehicle_local_position``, in a log without the truth) minus
the setpoint (``vehicle_local_position_setpoint``) at the setpoint's samples
while the mode is ``AUTO_MISSION``, armed and off the ground (as
:func:`sitl.report.tracking_error` takes it from the full-rate record);
the failsafes (``vehicle_status.failsafe`` going true: when, the mode it
switched to, the warning logged then).

The same figures come from the full-rate record (:func:`sitl.report.record_log_figures`):
equal to float32's precision for a log at full rate (``--ulog-full-rate``);
at PX4's logging intervals the error is taken at the setpoint's 10 Hz samples.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from pathlib import Path

import numpy as np

from controller.flightlog.px4 import NAV_STATE_NAMES
from controller.flightlog.reader import ULogData, ULogReadError, read_ulog
from sitl.report import AIRBORNE_M, LogFigures, mode_segments, rms_of

__all__ = ["log_figures", "summary_text", "main", "ULogReadError"]

_MISSION = next(k for k, v in NAV_STATE_NAMES.items() if v == "AUTO_MISSION")


def _at(t_query: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The step function ``values`` (changing at ``t``) at ``t_query`` (the first value before the first change)."""
    i = np.searchsorted(t, t_query, side="right") - 1
    return values[np.clip(i, 0, len(values) - 1)]


def log_figures(log: ULogData) -> LogFigures:
    """The figures of a flight log (module docstring)."""
    if ("vehicle_status", 0) not in log.data:
        raise ULogReadError("the log has no vehicle_status: no modes to tell")
    st = log.topic("vehicle_status")
    ts = st["timestamp"].astype(np.int64)
    nav = st["nav_state"].astype(np.int64)
    armed = st["arming_state"].astype(np.int64) == 2
    first = min(int(rec["timestamp"][0]) for rec in log.data.values() if len(rec))
    last = log.last_us
    modes = mode_segments(ts / 1e6, nav, last / 1e6)
    err = np.empty((0, 3))
    try:
        sp = log.topic("vehicle_local_position_setpoint")
    except KeyError:
        sp = None
    if sp is not None and len(sp["timestamp"]):
        name = "vehicle_local_position_groundtruth"
        if (name, 0) not in log.data:
            name = "vehicle_local_position"
        pos = log.topic(name)
        tp = pos["timestamp"].astype(np.int64)
        tsp = sp["timestamp"].astype(np.int64)
        j = np.searchsorted(tp, tsp)
        ok = (j < len(tp)) & (tp[np.minimum(j, len(tp) - 1)] == tsp)  # the samples at the setpoint's times
        j = j[ok]
        p = np.column_stack([pos[a][j] for a in "xyz"]).astype(np.float64)
        r = np.column_stack([sp[a][ok] for a in "xyz"]).astype(np.float64)
        flying = (_at(tsp[ok], ts, nav) == _MISSION) & _at(tsp[ok], ts, armed) & (p[:, 2] < -AIRBORNE_M)
        err = p[flying] - r[flying]
    rms, mx, n = rms_of(err)
    failsafes = []
    fs = st["failsafe"].astype(bool)
    rising = np.flatnonzero(fs & ~np.r_[False, fs[:-1]])
    for i in rising:
        said = [text for t_us, sev, text in log.messages if t_us == ts[i] and sev <= 4]  # WARNING or worse
        failsafes.append((ts[i] / 1e6, NAV_STATE_NAMES.get(int(nav[i]), str(int(nav[i]))), "; ".join(said)))
    return LogFigures(start_s=first / 1e6, duration_s=(last - first) / 1e6, modes=modes, rms_m=rms, max_error_m=mx,
                      samples=n, failsafes=failsafes)


def summary_text(path: Path, log: ULogData, fig: LogFigures) -> str:
    """The lines ``vtol-sitl log`` prints."""
    rel = log.info.get("ver_sw_release")
    version = f"PX4 v{rel >> 24 & 255}.{rel >> 16 & 255}.{rel >> 8 & 255}" if isinstance(rel, int) else "PX4"
    utc = ""
    try:
        gps = log.topic("vehicle_gps_position")
        u = int(gps["time_utc_usec"][0] - (int(gps["timestamp_sample"][0]) - int(fig.start_s * 1e6)))
        utc = ", UTC " + _dt.datetime.fromtimestamp(u / 1e6, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")
    except (KeyError, IndexError, OverflowError, ValueError):
        pass
    lines = [f"{path}: {version} ({log.info.get('ver_hw', '?')}), {fig.duration_s:.3f} s logged from "
             f"t = {fig.start_s:.3f} s{utc}" + (" (the file is damaged: read up to the damage)" if log.corrupt else "")]
    lines.append("modes:")
    for name, t0, t1 in fig.modes:
        lines.append(f"  {t0:9.3f} - {t1:9.3f} s  {name:<14s} {t1 - t0:8.3f} s")
    if fig.samples:
        rms = ", ".join(f"{v:.4f}" for v in fig.rms_m)
        lines.append(f"RMS tracking error in AUTO_MISSION [north, east, down] = [{rms}] m, max {fig.max_error_m:.4f} m "
                     f"({fig.samples} samples)")
    else:
        lines.append("RMS tracking error: no samples in AUTO_MISSION off the ground")
    if fig.failsafes:
        lines.append(f"failsafes: {len(fig.failsafes)}")
        for t, mode, said in fig.failsafes:
            lines.append(f"  {t:9.3f} s  {mode}" + (f": {said}" if said else ""))
    else:
        lines.append("failsafes: none")
    return "\n".join(lines)


def build_parser(prog: str = "vtol-sitl log") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Summarise a PX4 ULog flight log (flight.ulg, or a log "
                                                       "downloaded from the vehicle): duration, modes, tracking "
                                                       "error, failsafes.")
    p.add_argument("log", metavar="FILE.ulg", help="the flight log")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH", help="write the figures here as JSON "
                                                                                   "too ('-': only to stdout)")
    return p


def main(argv: list[str] | None = None, prog: str = "vtol-sitl log") -> int:
    args = build_parser(prog).parse_args(argv)
    path = Path(args.log)
    log = read_ulog(path)
    fig = log_figures(log)
    if args.json_path == "-":
        print(json.dumps(fig.as_dict(), indent=2))
        return 0
    print(summary_text(path, log, fig))
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(fig.as_dict(), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
