"""Where a ``vtol-sitl fly`` step goes: the whole flight traced on one clock, in every process.

Flies a mission as ``vtol-sitl fly`` does (:func:`sitl.fly.fly`: three
processes, the EKF on the simulated sensors, the Autopilot in MISSION, the
full-rate records, the adapter), with the simulator and the controller
started through this file (``--traced-child``), which wraps their per-step
calls and reads ``time.perf_counter_ns`` (CLOCK_MONOTONIC: one clock for every
process of the machine) at each edge:

simulator (``sitl.runtime.lockstep.Lockstep``, per integrated step ``k``)
    ``step``: the step from the end of the last plant step to the end of this
    one; in it the state read and ``t_after`` before the encode, the encode
    (``SensedStateMsg``), the ``put``, the wait for the command, the gate (the
    clock standing still: a look of the flight check), the recorder and the
    battery, the plant kernel (RK4, wind, sensors);
controller (``controller.transport.node.ControllerNode._handle``, per state)
    the decode and checks (``on_state`` up to the estimator), the EKF update,
    the Autopilot around the law, the law (``Controller.update``), the reply's
    ``put``; after the reply: the record row, ``prepare``, status and events;
    then the wait until the next state.

Joined by step number: *state out* (simulator ``put`` returned to the
controller's handler entered) and *command back* (controller ``put`` entered
to the simulator's receive returned). Besides, the CPU time of each process
over the flight (``/proc/PID/stat``, this process included: the ground
station and the flight check), per step.

    python benchmarks/trace_fly.py [--mission missions/paper-spiral.waypoints] [--json out.json]

Used by ``benchmarks/bench_stack.py`` (the work of both sides, for the limit).
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CLOCK = time.perf_counter_ns
# simulator row: seq, then the edges (ns) of one integrated step
SIM_FIELDS = ("seq", "enc0", "enc1", "pub0", "pub1", "cmd", "exch1", "gate0", "gate1", "rec0", "rec1", "plant0",
              "plant1")
# controller row: seq, then the edges of one handled state
CTL_FIELDS = ("seq", "in", "est0", "est1", "pil0", "law0", "law1", "pil1", "onstate1", "put0", "put1", "rec0", "rec1",
              "prep0", "prep1", "stat0", "stat1", "ev0", "ev1", "end")


# ----------------------------------------------------------------------
# in the traced children
# ----------------------------------------------------------------------
def _timed(fn, cur: list, i0: int, i1: int):
    def wrapper(*a, **kw):
        cur[i0] = CLOCK()
        try:
            return fn(*a, **kw)
        finally:
            cur[i1] = CLOCK()
    return wrapper


def _hook_sim(out: Path) -> None:
    from sitl.runtime import lockstep, node

    rows: list[tuple] = []
    cur = [0] * len(SIM_FIELDS)
    ix = {n: k for k, n in enumerate(SIM_FIELDS)}
    init = lockstep.Lockstep.__init__

    def traced_init(self, plant, peer, *a, **kw) -> None:
        init(self, plant, peer, *a, **kw)
        self._encode = _timed(self._encode, cur, ix["enc0"], ix["enc1"])
        exchange = self._exchange

        def traced_exchange(seq, t, payload):
            r = exchange(seq, t, payload)
            cur[ix["exch1"]] = CLOCK()
            return r

        self._exchange = traced_exchange
        self._wait_gate = _timed(self._wait_gate, cur, ix["gate0"], ix["gate1"])
        if self.recorder is not None:
            self.recorder = _timed(self.recorder, cur, ix["rec0"], ix["rec1"])
        step = plant.step

        def traced_plant_step(*a, **kw):
            cur[ix["plant0"]] = CLOCK()
            step(*a, **kw)
            cur[ix["plant1"]] = CLOCK()
            cur[0] = self.seq
            rows.append(tuple(cur))
            for k in range(1, len(cur)):
                cur[k] = 0

        plant.step = traced_plant_step
        if hasattr(peer, "publish_state"):
            peer.publish_state = _timed(peer.publish_state, cur, ix["pub0"], ix["pub1"])
            receive = peer.receive

            def traced_receive(timeout):
                r = receive(timeout)
                if r is not None:
                    cur[ix["cmd"]] = CLOCK()
                return r

            peer.receive = traced_receive

    lockstep.Lockstep.__init__ = traced_init
    run = node.SimServer.run

    def traced_run(self, *a, **kw):
        try:
            return run(self, *a, **kw)
        finally:
            _dump(out, rows, SIM_FIELDS)

    node.SimServer.run = traced_run


def _hook_controller(out: Path) -> None:
    from controller.transport import node

    rows: list[tuple] = []
    cur = [0] * len(CTL_FIELDS)
    ix = {n: k for k, n in enumerate(CTL_FIELDS)}
    init, handle, stop = node.ControllerNode.__init__, node.ControllerNode._handle, node.ControllerNode.stop

    class _TimedPut:
        def __init__(self, pub) -> None:
            self._pub = pub

        def put(self, payload) -> None:
            cur[ix["put0"]] = CLOCK()
            self._pub.put(payload)
            cur[ix["put1"]] = CLOCK()

        def __getattr__(self, name):
            return getattr(self._pub, name)

    def traced_init(self, *a, **kw) -> None:
        init(self, *a, **kw)
        self._cmd_pub = _TimedPut(self._cmd_pub)
        loop = self.loop
        loop.estimator.update = _timed(loop.estimator.update, cur, ix["est0"], ix["est1"])
        loop.pilot.step = _timed(loop.pilot.step, cur, ix["pil0"], ix["pil1"])
        ctl = getattr(loop.pilot, "controller", None)
        if ctl is not None:
            ctl.update = _timed(ctl.update, cur, ix["law0"], ix["law1"])
        on_state = loop.on_state

        def traced_on_state(payload):
            r = on_state(payload)
            cur[ix["onstate1"]] = CLOCK()
            return r

        loop.on_state = traced_on_state
        loop.prepare = _timed(loop.prepare, cur, ix["prep0"], ix["prep1"])
        if self.recorder is not None:
            self.recorder.append = _timed(self.recorder.append, cur, ix["rec0"], ix["rec1"])
        self._publish_status = _timed(self._publish_status, cur, ix["stat0"], ix["stat1"])
        self._publish_events = _timed(self._publish_events, cur, ix["ev0"], ix["ev1"])

    def traced_handle(self, payload) -> None:
        cur[ix["in"]] = CLOCK()
        steps = self.loop.steps
        handle(self, payload)
        cur[ix["end"]] = CLOCK()
        if self.loop.steps != steps:  # a new step (not a repeat)
            cur[0] = self.loop.last_seq
            rows.append(tuple(cur))
        for k in range(len(cur)):
            cur[k] = 0

    def traced_stop(self) -> None:
        stop(self)
        _dump(out, rows, CTL_FIELDS)

    node.ControllerNode.__init__, node.ControllerNode._handle = traced_init, traced_handle
    node.ControllerNode.stop = traced_stop


def _dump(out: Path, rows: list, fields: tuple) -> None:
    if out.exists():
        return
    arr = np.array(rows, dtype=np.int64).reshape(-1, len(fields))
    tmp = out.with_name(out.name + ".tmp.npy")
    np.save(tmp, arr)
    os.replace(tmp, out)


def traced_child(module: str, out: str, argv: list[str]) -> None:
    """Run ``python -m module argv`` with its per-step edges recorded into ``out`` (.npy)."""
    import runpy

    path = Path(out)
    if module == "sitl":
        _hook_sim(path)
    elif module == "controller":
        _hook_controller(path)
    sys.argv = [module, *argv]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


# ----------------------------------------------------------------------
# in the flying process
# ----------------------------------------------------------------------
def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (all its threads) so far."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def fly_traced(mission: str, folder: Path, *, estimator: str = "ekf", sensors: bool = True, wind: str = "none",
               seed: int = 0) -> dict:
    """Fly ``mission`` as ``vtol-sitl fly`` does, traced; the rows of both sides and the CPU of each process."""
    from sitl import fly as fly_mod
    from sitl.api import vehicle as vehicle_mod
    from sitl.runtime import launcher

    traces = {role: folder / f"trace-{role}.npy" for role in ("sim", "controller")}
    for p in traces.values():
        p.unlink(missing_ok=True)
    argv = launcher.Stack.argv
    me = str(Path(__file__).resolve())

    def traced_argv(self, role, p):
        args = argv(self, role, p)
        if role in traces:  # [python, -m, module, ...] -> [python, this file, --traced-child, module, out, ...]
            args = [args[0], me, "--traced-child", args[2], str(traces[role]), *args[3:]]
        return args

    cpu: dict = {}
    run_until = vehicle_mod.Vehicle.run_until

    def timed_run_until(self, *a, **kw):
        procs = {mp.name: mp.pid for mp in self._stack.processes}
        procs["fly (ground station, checks)"] = os.getpid()
        c0 = {n: _cpu_s(pid) for n, pid in procs.items()}
        w0, s0 = time.perf_counter(), self._state.seq
        try:
            return run_until(self, *a, **kw)
        finally:
            cpu.update(wall=time.perf_counter() - w0, steps=self._state.seq - s0,
                       cpu={n: _cpu_s(pid) - c0[n] for n, pid in procs.items()})

    launcher.Stack.argv, vehicle_mod.Vehicle.run_until = traced_argv, timed_run_until
    try:
        res = fly_mod.fly(mission, folder / "fly", progress=False, plots=False, log=lambda *a: None,
                          estimator=estimator, sensors=sensors, wind=wind, seed=seed)
    finally:
        launcher.Stack.argv, vehicle_mod.Vehicle.run_until = argv, run_until
    deadline = time.monotonic() + 10.0
    while not all(p.exists() for p in traces.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    sim, ctl = (np.load(traces[r]) for r in ("sim", "controller"))
    return {"sim": sim, "controller": ctl, "cpu": cpu, "summary": res.summary()}


def _col(arr: np.ndarray, fields: tuple, name: str) -> np.ndarray:
    return arr[:, fields.index(name)]


def parts(tr: dict) -> dict[str, np.ndarray]:
    """Per-step durations (ns) of every part, both sides joined by step number (module docstring)."""
    sim, ctl = tr["sim"], tr["controller"]
    S = {n: _col(sim, SIM_FIELDS, n) for n in SIM_FIELDS}
    C = {n: _col(ctl, CTL_FIELDS, n) for n in CTL_FIELDS}
    out: dict[str, np.ndarray] = {}
    # the simulator's own step, from the end of the last plant step
    prev_end = np.concatenate([[S["plant1"][0]], S["plant1"][:-1]])
    ok = np.concatenate([[False], np.diff(S["seq"]) == 1])
    gate = np.where(S["gate0"] > 0, S["gate1"] - S["gate0"], 0)
    rec = np.where(S["rec0"] > 0, S["rec1"] - S["rec0"], 0)
    out["sim: step (plant end to plant end)"] = (S["plant1"] - prev_end)[ok]
    out["sim: state read, t_after"] = (S["enc0"] - prev_end)[ok]
    out["sim: encode SensedStateMsg"] = (S["enc1"] - S["enc0"])[ok]
    out["sim: put state"] = (S["pub1"] - S["pub0"])[ok]
    out["sim: wait for the command"] = (S["cmd"] - S["pub1"])[ok]
    out["sim: command check"] = (S["exch1"] - S["cmd"])[ok]
    out["sim: gate (clock stands)"] = gate[ok]
    out["sim: record + battery"] = rec[ok]
    out["sim: plant kernel (RK4, wind, sensors)"] = (S["plant1"] - S["plant0"])[ok]
    out["sim: rest of the loop"] = (out["sim: step (plant end to plant end)"] - sum(
        out[k] for k in ("sim: state read, t_after", "sim: encode SensedStateMsg", "sim: put state",
                         "sim: wait for the command", "sim: command check", "sim: gate (clock stands)",
                         "sim: record + battery", "sim: plant kernel (RK4, wind, sensors)")))
    # the controller, joined by step
    idx = {int(s): k for k, s in enumerate(C["seq"])}
    pairs = [(i, idx[int(s)]) for i, s in enumerate(S["seq"]) if ok[i] and int(s) in idx]
    si = np.array([a for a, _ in pairs], dtype=int)
    ci = np.array([b for _, b in pairs], dtype=int)
    law = np.where(C["law0"] > 0, C["law1"] - C["law0"], 0)[ci]
    pil = (C["pil1"] - C["pil0"])[ci]
    est = (C["est1"] - C["est0"])[ci]
    out["wire: state out (sim put -> ctl handler)"] = C["in"][ci] - S["pub1"][si]
    out["ctl: decode, checks"] = (C["est0"] - C["in"])[ci]
    out["ctl: EKF update"] = est
    out["ctl: Autopilot around the law"] = pil - law
    out["ctl: law (Wang-Su update)"] = law
    out["ctl: reply pack"] = (C["onstate1"] - C["pil1"])[ci]
    out["ctl: put command"] = (C["put1"] - C["put0"])[ci]
    out["wire: command back (ctl put -> sim has it)"] = S["cmd"][si] - C["put0"][ci]
    out["ctl: to the reply (handler in -> put done)"] = (C["put1"] - C["in"])[ci]
    out["ctl: after: record row"] = np.where(C["rec0"] > 0, C["rec1"] - C["rec0"], 0)[ci]
    out["ctl: after: prepare"] = np.where(C["prep0"] > 0, C["prep1"] - C["prep0"], 0)[ci]
    out["ctl: after: status + estimate"] = np.where(C["stat0"] > 0, C["stat1"] - C["stat0"], 0)[ci]
    out["ctl: after: events"] = np.where(C["ev0"] > 0, C["ev1"] - C["ev0"], 0)[ci]
    out["ctl: after the reply (put done -> handler end)"] = (C["end"] - C["put1"])[ci]
    nxt = {int(s): k for k, s in enumerate(C["seq"])}
    nxt_in = np.array([C["in"][nxt[int(C["seq"][c]) + 1]] if int(C["seq"][c]) + 1 in nxt else -1 for c in ci])
    has = nxt_in > 0
    slack = np.where(has, nxt_in - C["end"][ci], 0)
    out["ctl: idle (handler end -> next state in)"] = slack
    gated = gate[si] > 0
    out["_gated"] = gated
    out["_sim_work"] = (S["exch1"] - S["cmd"] + rec + S["plant1"] - S["plant0"] + S["enc1"] - S["enc0"]
                        + S["enc0"] - prev_end)[si]
    out["_ctl_work"] = (C["put1"] - C["in"])[ci]
    return out


def table(tr: dict) -> list[str]:
    """The per-part lines: median and p99 (us) over the steps, the gated steps apart."""
    p = parts(tr)
    gated = p.pop("_gated")
    sim_w, ctl_w = p.pop("_sim_work"), p.pop("_ctl_work")
    lines = []
    n = len(gated)
    for name, v in p.items():
        v = np.asarray(v, dtype=float) / 1e3
        if name == "sim: gate (clock stands)":
            g = v[v > 0] if name.startswith("sim:") and len(v) == len(gated) else v
            stops = len(g)
            lines.append(f"  {name:46s} {np.median(g) if stops else 0:9.1f} {np.percentile(g, 99) if stops else 0:9.1f}"
                         f"   per stop, {stops} stops; {g.sum() / max(n, 1):.1f} us per step")
            continue
        lines.append(f"  {name:46s} {np.median(v):9.1f} {np.percentile(v, 99):9.1f}   mean {v.mean():.1f}")
    lines.append(f"  {'work of both sides on the path (median)':46s} {np.median((sim_w + ctl_w) / 1e3):9.1f}")
    cpu = tr["cpu"]
    steps = max(cpu.get("steps", 0), 1)
    lines.append(f"  CPU per step, each process ({steps} steps, {cpu.get('wall', 0):.1f} s wall, "
                 f"{steps * 0.002 / max(cpu.get('wall', 1e-9), 1e-9):.2f}x real time):")
    for name, s in cpu.get("cpu", {}).items():
        lines.append(f"    {name:44s} {s / steps * 1e6:9.1f} us")
    total = sum(cpu.get("cpu", {}).values())
    lines.append(f"    {'all':44s} {total / steps * 1e6:9.1f} us  ({total / max(cpu.get('wall', 1e-9), 1e-9):.2f} "
                 f"cores busy on average)")
    return lines


def work_us(tr: dict) -> float:
    """Median work of both sides on a step's path (us): what the limit 2 ms / (RTT + work) is made of."""
    p = parts(tr)
    return float(np.median((p["_sim_work"] + p["_ctl_work"]) / 1e3))


def main() -> None:
    if sys.argv[1:2] == ["--traced-child"]:  # before any parsing: the child's options are its own
        traced_child(sys.argv[2], sys.argv[3], sys.argv[4:])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="missions/paper-spiral.waypoints")
    ap.add_argument("--estimator", default="ekf", choices=("ekf", "truth"))
    ap.add_argument("--no-sensors", action="store_true")
    ap.add_argument("--wind", default="none")
    ap.add_argument("--json", default=None, help="also write the per-part figures here")
    ap.add_argument("--keep", default=None, metavar="DIR", help="fly into DIR and keep it (the record, the logs)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="vtol-trace-") as d:
        folder = Path(a.keep) if a.keep else Path(d)
        folder.mkdir(parents=True, exist_ok=True)
        tr = fly_traced(str(ROOT / a.mission) if not Path(a.mission).is_absolute() else a.mission, folder,
                        estimator=a.estimator, sensors=not a.no_sensors, wind=a.wind)
    s = tr["summary"]
    print(f"vtol-sitl fly {a.mission} traced on one clock: {len(tr['sim'])} simulator steps, "
          f"{len(tr['controller'])} controller steps; {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; "
          f"{s['realtime_factor']:.2f}x real time (traced), digest {s['digest'][:19]}")
    print(f"  {'part':46s} {'median':>9s} {'p99':>9s}   (us per step)")
    for line in table(tr):
        print(line)
    if a.json:
        p = parts(tr)
        p.pop("_gated")
        Path(a.json).write_text(json.dumps({k: {"median_us": float(np.median(v) / 1e3),
                                                "p99_us": float(np.percentile(v, 99) / 1e3)}
                                            for k, v in p.items()} | {"cpu": tr["cpu"], "summary": s}, indent=1))


if __name__ == "__main__":
    main()
