"""Generated command sequences: Hypothesis strategies for every step a ground tool sends, and the state machine.

Not a test module (``tests/test_command_sequences.py`` runs it). Each example
is a :class:`~hypothesis.stateful.RuleBasedStateMachine` run: a fresh stepped
vehicle (:class:`sequence_driver.SequenceDriver`), a sequence of :class:`sequence_steps.Step`
drawn from :data:`STEPS` (commands with random parameters, NaN where MAVLink
allows it, each followed by 0-20 s of simulated waiting), then LAND. The
invariants are checked by the driver after every step and every simulated
second; a violation is one of the driver's failure classes, shrunk by
Hypothesis on its own. The failing example's note is its pymavlink script
(:func:`sequence_scripts.script`) and the line to add to the recorded
regressions (``Recorded(...)``).

Ranges (``docs/testing-sequences.md``): go-to targets, orbit centres, mission
items and offboard setpoints up to 200 m from home and 5-60 m up; takeoff
NaN (``MIS_TAKEOFF_ALT``) or 2-60 m; speeds NaN, -1 (default) or 1-15 m/s;
yaw NaN or any heading; orbit radius +-1-50 m or NaN, yaw behaviour 0-5;
sticks anywhere, streams 1-8 s; missions of 1-5 items.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from hypothesis import HealthCheck, Phase, note, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule

from link import modes
from sequence_driver import CONFIGS, Config, SequenceDriver, InvariantViolation
from sequence_scripts import script
from sequence_steps import S

__all__ = ["STEPS", "Stacks", "machine", "suite_settings", "soak_settings", "Recorded", "Found", "Cost", "failure_report", "shrink"]

NAN = math.nan
#: s simulated: the longest wait after a step (``PROPS_WAIT_MAX_S``, default 20; a soak may draw shorter ones,
#: more commands per simulated minute, the same checks).
WAIT_MAX_S = float(os.environ.get("PROPS_WAIT_MAX_S", "20"))
waits = st.integers(0, int(2 * WAIT_MAX_S)).map(lambda k: k / 2.0)  # s simulated, 0 to WAIT_MAX_S in halves
ups = st.integers(5, 60).map(float)  # m above home


def nan_or(s):
    return st.one_of(st.just(NAN), s)


@st.composite
def horizontal_offset(draw, max_m: int = 200):
    """A point up to ``max_m`` from home (m north, m east, to 0.1 m)."""
    r = draw(st.integers(0, max_m))
    bearing = math.radians(draw(st.integers(0, 359)))
    return round(r * math.cos(bearing), 1), round(r * math.sin(bearing), 1)


speeds = st.one_of(st.just(-1.0), st.just(NAN), st.integers(1, 15).map(float))
yaws = nan_or(st.integers(-180, 180).map(lambda d: round(math.radians(d), 3)))  # rad, as PX4 and MAVSDK send it
PX4_MODES = [(4, 3), (4, 4), (4, 5), (4, 6), (4, 2), (3, 0), (2, 0), (6, 0), (4, 1), (1, 0), (4, 0)]


def arm():
    return st.builds(lambda w: S("arm", w), waits)


def takeoff():
    return st.builds(lambda alt, w: S("takeoff", w, alt=alt), nan_or(st.integers(2, 60).map(float)), waits)


def land():
    return st.builds(lambda w: S("land", w), waits)


def set_mode():
    return st.builds(lambda m, msg, w: S("set_mode", w, main=m[0], sub=m[1], message=msg),
                     st.sampled_from(PX4_MODES), st.booleans(), waits)


def pause():
    return st.builds(lambda form, w: S("pause", w, form=form), st.sampled_from(["reposition", "pause", "continue"]),
                     waits)


def goto():
    return st.builds(lambda ne, up, speed, yaw, flags, form, w: S("goto", w, n=ne[0], e=ne[1], up=up, speed=speed,
                                                                  yaw=yaw, flags=flags, form=form),
                     horizontal_offset(), ups, speeds, yaws, st.sampled_from([1, 0]), st.sampled_from(["int", "long", "int_qgc"]),
                     waits)


def change_alt():
    return st.builds(lambda up, form, w: S("change_alt", w, up=up, form=form), ups, st.sampled_from(["long", "int"]),
                     waits)


def orbit():
    radius = nan_or(st.builds(lambda r, sign: float(r * sign), st.integers(1, 50), st.sampled_from([1, -1])))
    centre = st.one_of(st.just((NAN, NAN)), horizontal_offset())
    return st.builds(lambda r, speed, yb, c, up, form, w: S("orbit", w, radius=r, speed=speed, yaw_behaviour=yb,
                                                            n=c[0], e=c[1], up=up, form=form),
                     radius, nan_or(st.integers(1, 10).map(float)), st.integers(0, 5), centre, nan_or(ups),
                     st.sampled_from(["int", "long"]), waits)


def rtl():
    return st.builds(lambda w: S("rtl", w), waits)


def disarm():
    return st.builds(lambda force, w: S("disarm", w, force=force), st.sampled_from([False, False, True]), waits)


def param_set():
    choice = st.one_of(
        st.tuples(st.just("RTL_RETURN_ALT"), st.integers(5, 60).map(float)),
        st.tuples(st.just("MIS_TAKEOFF_ALT"), st.integers(1, 20).map(float)),
        st.tuples(st.just("MPC_XY_CRUISE"), st.integers(1, 12).map(float)),
    )
    return st.builds(lambda nv, w: S("param", w, name=nv[0], value=nv[1]), choice, waits)


@st.composite
def mission_item(draw):
    kind = draw(st.sampled_from(["WAYPOINT", "TAKEOFF", "LOITER_TIME", "LOITER_TURNS", "LAND", "RETURN_TO_LAUNCH",
                                 "DO_CHANGE_SPEED", "DELAY"]))
    n, e = draw(horizontal_offset())
    up = draw(ups)
    if kind == "WAYPOINT":
        return (kind, n, e, up, float(draw(st.integers(0, 5))), 0.0)  # hold time, s
    if kind == "LOITER_TIME":
        return (kind, n, e, up, float(draw(st.integers(0, 10))), 0.0)
    if kind == "LOITER_TURNS":
        return (kind, n, e, up, float(draw(st.integers(1, 2))), float(draw(st.integers(2, 30)) * draw(
            st.sampled_from([1, -1]))))
    if kind == "DO_CHANGE_SPEED":
        return (kind, 0.0, 0.0, 0.0, float(draw(st.integers(1, 12))), 0.0)
    if kind == "DELAY":
        return (kind, 0.0, 0.0, 0.0, float(draw(st.integers(0, 10))), 0.0)
    if kind in ("LAND", "TAKEOFF"):
        return (kind, n, e, up, 0.0, 0.0)
    return (kind, 0.0, 0.0, 0.0, 0.0, 0.0)


def upload():
    return st.builds(lambda items, w: S("upload", w, items=tuple(items)), st.lists(mission_item(), min_size=1,
                                                                                  max_size=5), waits)


def mission_start():
    return st.builds(lambda first, w: S("mission_start", w, first=first), st.integers(0, 4), waits)


def set_current():
    return st.builds(lambda seq, form, w: S("set_current", w, seq=seq, form=form), st.integers(0, 4),
                     st.sampled_from(["message", "command"]), waits)


@st.composite
def offboard(draw):
    duration = float(draw(st.integers(1, 8)))
    message, w = draw(st.booleans()), draw(waits)
    if draw(st.booleans()):
        n, e = draw(horizontal_offset())
        return S("offboard", w, setpoint="position", n=n, e=e, up=draw(ups), yaw=draw(yaws), duration=duration,
                 message=message)
    vel = st.integers(-50, 50).map(lambda k: k / 10.0)  # m/s
    return S("offboard", w, setpoint="velocity", vn=draw(vel), ve=draw(vel), vd=draw(st.integers(-20, 20).map(
        lambda k: k / 10.0)), duration=duration, message=message)


def sticks():
    axis = st.integers(-1000, 1000)
    return st.builds(lambda main, x, y, z, r, d, msg, w: S("sticks", w, main=main, x=x, y=y, z=z, r=r,
                                                           duration=float(d), message=msg),
                     st.sampled_from([modes.MAIN_POSCTL, modes.MAIN_ALTCTL]), axis, axis, st.integers(0, 1000), axis,
                     st.integers(1, 8), st.booleans(), waits)


#: (weight, strategy): the simple and the flight-making steps first (Hypothesis shrinks towards them).
_TABLE = [(1, arm()), (2, takeoff()), (1, land()), (2, set_mode()), (1, pause()), (3, goto()), (1, change_alt()),
          (2, orbit()), (1, rtl()), (1, disarm()), (1, param_set()), (2, upload()), (1, mission_start()),
          (1, set_current()), (2, offboard()), (2, sticks())]
STEPS = st.one_of(*[s for w, s in _TABLE for _ in range(w)])
#: How a sequence begins: on the ground as it is, or (mostly) armed and taking off, as a script starts a flight.
START = st.one_of(st.just(()), st.tuples(arm(), takeoff()), st.tuples(arm(), takeoff()), st.tuples(arm(), takeoff()),
                  st.tuples(takeoff(), arm()))


def failure_report(config: Config, failure, steps, log, name: str = "found", classes=None) -> str:
    """What a failing sequence prints: its class, its pymavlink script and its line for the recorded list.

    ``classes``: every failure class the sequence shows flown to the end (default: ``failure``'s).
    """
    body = ",\n    ".join(repr(s) for s in steps)
    cls = type(failure).__name__ if failure is not None else "passed"
    names = tuple(classes) if classes else (cls,)
    return (f"=== {cls}: {failure}\n--- pymavlink script ---\n{script(config, log, failure, name)}\n"
            f"--- recorded regression ---\nRecorded({name!r}, {config.name!r}, {names!r}, [\n    {body},\n])\n")


class Recorded:
    """A sequence that once failed, kept as a named, deterministic regression.

    ``failures``: the failure classes it showed, flown to the end
    (:func:`sequence_driver.replay` with ``keep_going``); a class not among
    them is a new failure.
    """

    def __init__(self, name: str, config: str, failures, steps: list) -> None:
        if config not in CONFIGS:
            raise ValueError(f"{name}: configuration {config!r}: one of {', '.join(CONFIGS)}")
        self.name, self.config, self.steps = name, config, list(steps)
        self.failures = (failures,) if isinstance(failures, str) else tuple(failures)

    def __repr__(self) -> str:
        return f"Recorded({self.name!r}, {self.config!r}, {self.failures!r}, {len(self.steps)} steps)"


@dataclass
class Found:
    """A failure seen while searching: its class, its configuration and the steps that led to it."""

    config: Config
    failure: InvariantViolation
    steps: list
    log: list

    @property
    def cls(self) -> type[InvariantViolation]:
        return type(self.failure)


class Stacks:
    """Fresh vehicles of one configuration: the next one starts while the current one flies; used ones close behind.

    Every example still gets a stack of its own, started the same way, and a
    stepped vehicle waiting at its first step flies the same whatever the wall
    clock, so this changes the wall time, not the flights. The starts and
    closes run in one worker thread that lives as long as this object: the
    launcher ties each process to the thread that started it
    (``PR_SET_PDEATHSIG``), so a vehicle started in a thread that ends is
    stopped with it.
    """

    def __init__(self, config: Config, ahead: bool = True) -> None:
        self.config, self.ahead = config, ahead
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._next: queue.SimpleQueue | None = None
        self._worker = threading.Thread(target=self._work, name=f"stacks-{config.name}", daemon=True)
        self._worker.start()

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            kind, arg = job
            if kind == "start":
                try:
                    arg.put(self.config.vehicle())
                except BaseException as exc:  # handed to take()
                    arg.put(exc)
            else:
                try:
                    arg.close()
                except Exception:
                    pass

    def _start(self) -> queue.SimpleQueue:
        box: queue.SimpleQueue = queue.SimpleQueue()
        self._jobs.put(("start", box))
        return box

    def take(self):
        """A freshly started vehicle (waiting if it is not up yet); the next one starts now."""
        box = self._next if self._next is not None else self._start()
        self._next = self._start() if self.ahead else None
        got = box.get()
        if isinstance(got, BaseException):
            raise got
        return got

    def give_back(self, vehicle) -> None:
        """Close ``vehicle`` behind the next start."""
        self._jobs.put(("close", vehicle))

    def close(self) -> None:
        """Close the spare and every vehicle given back; end the worker."""
        if self._next is not None:
            got = self._next.get()
            if not isinstance(got, BaseException):
                self._jobs.put(("close", got))
            self._next = None
        self._jobs.put(None)
        self._worker.join()


def machine(config: Config, found: list[Found] | None = None, stats: list | None = None,
            stacks: Stacks | None = None) -> type[RuleBasedStateMachine]:
    """The state machine of ``config``: a fresh vehicle per example, one rule drawing any step, LAND at teardown.

    Without ``found`` a violation fails the example (Hypothesis reports it with
    its script as a note). With it (the soak) the violation ends the example
    quietly and is appended there, so the search goes on through every example
    and finds every class; shrink them with :func:`shrink` afterwards.
    ``stats`` gets one :class:`Cost` per example. With ``stacks`` the vehicles
    come from there (started ahead, closed behind); the caller closes it.
    """

    class CommandSequences(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            w0 = time.perf_counter()
            self.driver = SequenceDriver(config, stacks.take() if stacks is not None else None)
            self.cost = Cost(start_s=time.perf_counter() - w0)
            self._w = time.perf_counter()

        @initialize(steps=START)
        def start(self, steps) -> None:
            for step in steps:
                self.send(step)

        @rule(step=STEPS)
        def send(self, step) -> None:
            if self.driver.failure is not None:
                return  # the example ended at its violation (search mode)
            try:
                self.driver.apply(step)
            except InvariantViolation:
                if found is None:
                    raise

        def teardown(self) -> None:
            d = self.driver
            try:
                if d.failure is None:
                    try:
                        d.finish()
                    except InvariantViolation:
                        if found is None:
                            raise
            finally:
                self.cost.flight_s = time.perf_counter() - self._w
                self.cost.sim_s = d.v.state.t
                self.cost.steps = len(d.steps)
                w = time.perf_counter()
                if stacks is not None:
                    stacks.give_back(d.v)
                else:
                    d.close()
                self.cost.close_s = time.perf_counter() - w
                if stats is not None:
                    stats.append(self.cost)
                if d.failure is not None:
                    if found is not None:
                        found.append(Found(config, d.failure, list(d.steps), [list(e) for e in d.log]))
                    else:
                        note(failure_report(config, d.failure, d.steps, d.log))
                    out = os.environ.get("PROPS_FAILURES")
                    if out:
                        os.makedirs(out, exist_ok=True)
                        with open(os.path.join(out, f"{config.name}-{type(d.failure).__name__}.txt"), "a") as f:
                            f.write(failure_report(config, d.failure, d.steps, d.log) + "\n")

    CommandSequences.__name__ = CommandSequences.__qualname__ = f"CommandSequences_{config.name.replace('-', '_')}"
    return CommandSequences


@dataclass
class Cost:
    """The wall cost of one example: the stack's start, the flight (commands, waits, checks, LAND), the close."""

    start_s: float = 0.0
    flight_s: float = 0.0
    close_s: float = 0.0
    sim_s: float = 0.0
    steps: int = 0

    @staticmethod
    def summary(costs: list) -> str:
        if not costs:
            return "no examples"
        a = np.array([(c.start_s, c.flight_s, c.close_s, c.sim_s, c.steps) for c in costs])
        total = a[:, :3].sum(axis=1)
        return (f"{len(costs)} examples: {total.mean():.1f} s wall each (start {a[:, 0].mean():.1f} s, flight "
                f"{a[:, 1].mean():.1f} s, close {a[:, 2].mean():.1f} s; the start and close "
                f"{(a[:, 0] + a[:, 2]).sum() / total.sum():.0%} of the wall time), {a[:, 3].mean():.0f} s simulated "
                f"and {a[:, 4].mean():.1f} steps each, {a[:, 3].sum() / a[:, 1].sum():.1f}x real time in flight")


def shrink(found: Found, max_runs: int = 40, log=print, stacks: Stacks | None = None) -> Found:
    """The shortest sequence that still fails with ``found``'s class: steps dropped, then waits cut, greedily.

    Each try is a replay on a fresh vehicle (deterministic: the same steps fly
    the same; from ``stacks`` when given); at most ``max_runs`` of them.
    """
    cls = found.cls
    best = found
    runs = 0

    def attempt(steps) -> Found | None:
        nonlocal runs
        runs += 1
        d = SequenceDriver(found.config, stacks.take() if stacks is not None else None)
        try:
            for s in steps:
                d.apply(s)
            d.finish()
        except InvariantViolation:
            pass
        finally:
            if stacks is not None:
                stacks.give_back(d.v)
            else:
                d.close()
        ok = type(d.failure) is cls
        log(f"shrink {cls.__name__} try {runs}: {len(steps)} steps -> {'fails' if ok else 'passes'}")
        return Found(found.config, d.failure, list(d.steps), [list(e) for e in d.log]) if ok else None

    def budget() -> bool:
        return runs < max_runs

    # drop steps: chunks of halving size, the latest first
    size = max(1, len(best.steps) // 2)
    while size >= 1 and budget():
        i = len(best.steps) - size
        while i >= 0 and budget():
            cand = best.steps[:i] + best.steps[i + size:]
            got = attempt(cand) if cand else None
            if got is not None:
                best = got
                i = min(i, len(best.steps)) - size
            else:
                i -= size
        size //= 2
    # cut the waits: to nothing, else to half
    for k in range(len(best.steps)):
        for cut in (0.0, 0.5):
            if not budget() or k >= len(best.steps) or best.steps[k].wait_s == 0.0:
                break
            w = 0.0 if cut == 0.0 else math.floor(best.steps[k].wait_s) / 2.0
            if w == best.steps[k].wait_s:
                break
            cand = list(best.steps)
            cand[k] = replace(cand[k], wait_s=w)
            got = attempt(cand)
            if got is not None:
                best = got
                break
    return best


_COMMON = dict(deadline=None, suppress_health_check=list(HealthCheck), print_blob=True)


def suite_settings(examples: int, steps: int) -> settings:
    """The suite's run: derandomized (the same sequences every time), no database, reported as found.

    No shrinking: each try is a whole flight; a failure is reported with its
    script, and :func:`shrink` (the soak) makes it short.
    """
    return settings(max_examples=examples, stateful_step_count=steps, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate), **_COMMON)


def soak_settings(examples: int, steps: int) -> settings:
    """The soak's search: random sequences (``--hypothesis-seed`` fixes them), every example run, no shrinking."""
    return settings(max_examples=examples, stateful_step_count=steps, derandomize=False, database=None,
                    phases=(Phase.generate,), **_COMMON)
