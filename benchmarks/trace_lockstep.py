"""Where a two-process lockstep step goes: both sides traced on one clock.

The simulator side (this process, ``SimServer``) and the controller (a child
running ``python -m controller`` with its node's handler and command
publisher wrapped) read ``time.perf_counter_ns`` (CLOCK_MONOTONIC, one clock
for every process of the machine) at each step's four edges:

- ``s_pub``: the simulator publishes state ``k`` (encoded);
- ``c_in``: the controller has it (``recv`` returned, payload copied);
- ``c_put``: the controller's command is handed to zenoh;
- ``s_in``: the simulator has the command; ``s_pub`` of ``k + 1`` ends the step.

A step is then: state out (``c_in - s_pub``), the controller's work to its
reply (``c_put - c_in``), command back (``s_in - c_put``) and the simulator's
work (plant integration, record, encode: ``s_pub[k+1] - s_in``). The raw zenoh
round trip (``bench_lockstep.RawPinger``, the same payload sizes) is measured
interleaved with the traced chunks for comparison.

    python benchmarks/trace_lockstep.py [--steps 5000] [--chunks 5] [--spin-us 1000] [--no-pin]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def child_main(out: str, argv: list[str]) -> int:
    """The controller process, its per-step edges recorded; SIGUSR1 writes them to ``out`` (.npy)."""
    from controller import __main__ as ctl
    from controller.transport import node

    rows: list[tuple[int, int, int, int]] = []
    clock = time.perf_counter_ns
    handle, init = node.ControllerNode._handle, node.ControllerNode.__init__

    class _TimedPut:
        def __init__(self, pub) -> None:
            self._pub, self.t, self.t_end = pub, 0, 0

        def put(self, payload) -> None:
            self.t = clock()
            self._pub.put(payload)
            self.t_end = clock()

        def __getattr__(self, name):
            return getattr(self._pub, name)

    def traced_init(self, *a, **kw) -> None:
        init(self, *a, **kw)
        self._cmd_pub = _TimedPut(self._cmd_pub)

    def traced_handle(self, payload: bytes) -> None:
        t_in = clock()
        handle(self, payload)
        pub = self._cmd_pub
        rows.append((self.loop.last_seq if self.loop.last_seq is not None else -1, t_in, pub.t, pub.t_end))

    def dump(signum, frame) -> None:
        np.save(out + ".tmp.npy", np.array(rows, dtype=np.int64))
        os.replace(out + ".tmp.npy", out)

    node.ControllerNode.__init__, node.ControllerNode._handle = traced_init, traced_handle
    signal.signal(signal.SIGUSR1, dump)
    return ctl.main(argv)


def _pct(v: np.ndarray) -> str:
    return f"{np.median(v) / 1e3:7.1f} us  (mean {v.mean() / 1e3:7.1f}, p90 {np.percentile(v, 90) / 1e3:7.1f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="traced steps per chunk")
    ap.add_argument("--chunks", type=int, default=5, help="traced chunks, each after a raw round-trip chunk")
    ap.add_argument("--spin-us", type=float, default=1000.0, help="both sides' try_recv polling before blocking")
    ap.add_argument("--no-pin", action="store_true", help="leave both processes to the scheduler")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a, rest = ap.parse_known_args()
    if a.child:
        sys.exit(child_main(a.child, rest))

    import bench_lockstep as bl

    bl.PIN = not a.no_pin and len(os.sched_getaffinity(0)) >= 2
    if bl.PIN:
        bl.pin_here(0)
    out = str(bl._WORK / "controller-trace.npy")
    raw = bl.RawPinger()
    two = bl.TwoProcess(controller_cmd=(sys.executable, __file__, "--child", out), spin_us=a.spin_us)
    clock = time.perf_counter_ns
    sim: list[tuple[int, int, int, int]] = []  # (seq, s_pub, s_pub_end, s_in)
    peer, ls = two.srv.peer, two.srv.lockstep
    publish, receive = peer.publish_state, peer.receive
    edge = {"pub": 0, "pub_end": 0}

    def traced_publish(payload: bytes) -> None:
        edge["pub"] = clock()
        publish(payload)
        edge["pub_end"] = clock()

    def traced_receive(timeout: float):
        r = receive(timeout)
        sim.append((ls.seq, edge["pub"], edge["pub_end"], clock()))
        return r

    raw_means, step_means = [], []
    try:
        peer.publish_state, peer.receive = traced_publish, traced_receive
        for _ in range(a.chunks):
            raw_means.append(raw.round_trips(1000))
            step_means.append(two.steps(a.steps))
        peer.publish_state, peer.receive = publish, receive
        os.kill(two.children[0].pid, signal.SIGUSR1)
        deadline = time.monotonic() + 10.0
        while not os.path.exists(out) and time.monotonic() < deadline:
            time.sleep(0.05)
        ctl = np.load(out)
    finally:
        raw.close()
        two.close()
    s = np.array(sim, dtype=np.int64)
    by_seq = {int(r[0]): r for r in ctl}
    rows = [(p, pe, i, *by_seq[q][1:]) for q, p, pe, i in s if int(q) in by_seq]
    m = np.array(rows, dtype=np.int64)
    s_pub, s_pub_end, s_in, c_in, c_put, c_put_end = m.T
    keep = np.diff(s_pub) < 50_000_000  # drop the gaps between chunks
    out_ = (c_in - s_pub)[:-1][keep]
    work_c = (c_put - c_in)[:-1][keep]
    back = (s_in - c_put)[:-1][keep]
    work_s = (s_pub[1:] - s_in[:-1])[keep]
    step = np.diff(s_pub)[keep]
    raw_all = np.array(raw.samples) * 1e9
    print(f"two-process lockstep traced on one clock: {len(step)} steps in {a.chunks} chunks; "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; "
          f"{'pinned: simulator core 0, controller core 1' if bl.PIN else 'not pinned'}; "
          f"spin {a.spin_us:g} us")
    print(f"  step (s_pub to s_pub)              : {_pct(step)}; chunk means {statistics.median(step_means) * 1e6:.1f} us")
    print(f"  state out (s_pub -> c_in)          : {_pct(out_)}")
    print(f"  controller work (c_in -> c_put)    : {_pct(work_c)}")
    print(f"  command back (c_put -> s_in)       : {_pct(back)}")
    print(f"  simulator work (s_in -> next s_pub): {_pct(work_s)}")
    print(f"  out + back                         : {_pct(out_ + back)}")
    print(f"    of which the two put() calls     : {_pct(((s_pub_end - s_pub) + (c_put_end - c_put))[:-1][keep])}")
    print(f"  raw zenoh round trip (interleaved) : {_pct(raw_all)}")
    print(f"  ratio (out + back) / raw, medians  : {np.median(out_ + back) / np.median(raw_all):.2f}; "
          f"work (both sides) / step: {np.median(work_c + work_s) / np.median(step):.2f}")


if __name__ == "__main__":
    main()
