"""Generated command sequences on the stepped vehicle: the invariants hold whatever a ground tool sends, whenever.

A stateful Hypothesis test (``tests/command_sequences.py``, the driver and its
invariants in ``tests/sequence_driver.py``, the steps in
``tests/sequence_steps.py``) over four configurations: the true state and the
EKF on the sensors, each with no wind and in moderate wind.

- ``test_generated_sequences_keep_the_invariants``: a fixed, derandomized set
  of sequences per configuration (the same every run);
- ``test_soak_finds_no_failure_class``: ``-m soak`` only, many random
  sequences (``PROPS_SOAK_EXAMPLES`` per configuration), every failure class
  shrunk to its shortest sequence and printed as a pymavlink script (and,
  with ``PROPS_FAILURES``, written there with the run's cost);
- ``test_recorded_sequence``: every sequence that ever failed, replayed by
  name (those still failing are strict xfails naming their class, so a fix
  shows up as XPASS);
- ``test_the_printed_script_flies_its_sequence``: the script printed for a
  failure is a runnable test.

Commands: ``docs/testing-sequences.md``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from math import nan

import pytest
from hypothesis.stateful import run_state_machine_as_test

from command_sequences import Cost, Recorded, Stacks, machine, failure_report, shrink, soak_settings, suite_settings
from sequence_driver import CONFIGS, InvariantViolation, replay
from sequence_scripts import script
from sequence_steps import S

pytestmark = pytest.mark.slow

SUITE_EXAMPLES = 3  # per configuration (each is a whole flight: a start, the steps, LAND; the first is the simplest)
SUITE_STEPS = 5  # steps at most per sequence
SOAK_EXAMPLES = int(os.environ.get("PROPS_SOAK_EXAMPLES", "250"))  # per configuration
SOAK_STEPS = int(os.environ.get("PROPS_SOAK_STEPS", "10"))
SOAK_SHRINK_RUNS = int(os.environ.get("PROPS_SOAK_SHRINK_RUNS", "30"))  # replays to shrink one failure class


@pytest.mark.timeout(3600)  # whole flights: minutes on a busy machine
@pytest.mark.parametrize("config", list(CONFIGS))
def test_generated_sequences_keep_the_invariants(config):
    costs: list = []
    stacks = Stacks(CONFIGS[config])
    try:
        run_state_machine_as_test(machine(CONFIGS[config], stats=costs, stacks=stacks),
                                  settings=suite_settings(SUITE_EXAMPLES, SUITE_STEPS))
    finally:
        stacks.close()
        print(f"{config}: {Cost.summary(costs)}")


@pytest.mark.soak
@pytest.mark.timeout(0)  # hours
@pytest.mark.parametrize("config", list(CONFIGS))
def test_soak_finds_no_failure_class(config):
    cfg = CONFIGS[config]
    found: list = []
    costs: list = []
    stacks = Stacks(cfg)
    try:
        run_state_machine_as_test(machine(cfg, found=found, stats=costs, stacks=stacks),
                                  settings=soak_settings(SOAK_EXAMPLES, SOAK_STEPS))
        line = f"{config}: {Cost.summary(costs)}; {len(found)} failing"
        print(line)
        out = os.environ.get("PROPS_FAILURES")
        if out:  # also where -n (pytest-xdist) does not show a worker's output
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, f"cost-{config}.txt"), "w") as fh:
                fh.write(line + "\n")
        reports = _shrink_and_report(cfg, found, len(costs), stacks)
    finally:
        stacks.close()
    assert not reports, f"{config}: failure classes {', '.join(sorted(reports))} (shrunk sequences above)"


def _shrink_and_report(cfg, found, examples, stacks) -> dict:
    """The shortest of each failure class, shrunk, replayed to the end for every class it shows, printed."""
    by_class: dict = {}
    config = cfg.name
    for f in found:  # the shortest of each class
        key = f.cls.__name__
        if key not in by_class or len(f.steps) < len(by_class[key].steps):
            by_class[key] = f
    reports = {}
    for name, f in sorted(by_class.items()):
        n = sum(1 for g in found if g.cls is f.cls)
        small = shrink(f, max_runs=SOAK_SHRINK_RUNS, stacks=stacks)
        every = replay(cfg, small.steps, keep_going=True).violations  # all it shows, flown to the end
        text = failure_report(cfg, small.failure, small.steps, small.log, f"{config}_{name}",
                      [type(e).__name__ for e in every])
        text += "".join(f"    {e}\n" for e in every)
        reports[name] = f"{name}: {n} of {examples} examples\n{text}"
        print(reports[name])
        out = os.environ.get("PROPS_FAILURES")
        if out:
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, f"shrunk-{config}-{name}.txt"), "w") as fh:
                fh.write(reports[name])
    return reports


# ---------------------------------------------------------------------------- every sequence that ever failed
RECORDED: list[Recorded] = [
    # MAVSDK-Python's goto.py: arm, takeoff, 1 s later Hold (DO_SET_MODE 129/4/3) and DO_REPOSITION (COMMAND_INT,
    # GLOBAL_INT, z AMSL) to a point 190 m west, 20 m up.
    Recorded("mavsdk_goto_one_second_into_takeoff", "truth", ("GroundedInFlight", "HardTouchdown"), [
        S("arm", 0.0),
        S("takeoff", 1.0, alt=nan),
        S("set_mode", 0.0, main=4, sub=3, message=False),
        S("goto", 30.0, n=0.0, e=-190.0, up=20.0, speed=-1.0, yaw=nan, flags=1, form="int"),
    ]),
    Recorded("mavsdk_goto_one_second_into_takeoff_ekf", "ekf",
             ("EstimateOffTruth", "GroundedInFlight", "AltitudeAboveCommanded", "ArmedOnGround", "LandDidNotFinish",
              "HardTouchdown"), [
        S("arm", 0.0),
        S("takeoff", 1.0, alt=nan),
        S("set_mode", 0.0, main=4, sub=3, message=False),
        S("goto", 20.0, n=0.0, e=-190.0, up=20.0, speed=-1.0, yaw=nan, flags=1, form="int"),
    ]),
    Recorded("orbit_two_seconds_into_takeoff", "truth",
             ("GroundedInFlight", "ArmedOnGround", "LandDidNotFinish", "HardTouchdown"), [
        S("arm", 0.0),
        S("takeoff", 2.0, alt=nan),
        S("orbit", 10.0, radius=nan, speed=3.0, yaw_behaviour=5, n=134.5, e=68.6, up=43.0, form="long"),
    ]),
    Recorded("altctl_stick_burst_then_hold_flies_away", "truth",
             ("FartherThanCommanded", "AltitudeAboveCommanded", "ArmedOnGround", "LandDidNotFinish"), [
        S("arm", 0.0),
        S("takeoff", 12.0, alt=7.0),
        S("sticks", 8.0, main=2, x=190, y=-344, z=393, r=-795, duration=1.0, message=False),
    ]),
    Recorded("offboard_from_the_ground_then_the_stream_stops", "truth-wind",
             ("AltitudeAboveCommanded", "FartherThanCommanded"), [
        S("arm", 0.0),
        S("offboard", 10.0, setpoint="position", n=59.1, e=-10.4, up=42.0, yaw=3.124, duration=4.0, message=True),
    ]),
    Recorded("posctl_stick_descent_into_the_ground", "truth", ("GroundedInFlight", "ArmedOnGround"), [
        S("arm", 0.0),
        S("takeoff", 12.0, alt=nan),
        S("sticks", 4.5, main=3, x=-108, y=516, z=269, r=141, duration=5.0, message=True),
    ]),
    Recorded("posctl_stick_descent_into_the_ground_ekf", "ekf", ("EstimateOffTruth", "GroundedInFlight", "ArmedOnGround"), [
        S("arm", 0.0),
        S("takeoff", 12.0, alt=nan),
        S("sticks", 4.5, main=3, x=-108, y=516, z=269, r=141, duration=5.0, message=True),
    ]),
    Recorded("armed_on_the_ground_never_disarms", "truth", ("ArmedOnGround", "LandDidNotFinish"), [
        S("arm", 0.0),
    ]),
    # ALTCTL, throttle low and pitched hard back: the reference ran on under the ground at 10 m/s, the touchdown's
    # stop made the law spike the thrust, and the vehicle was thrown up to 5.8 m (the soak, seed 11, shrunk).
    Recorded("altctl_descent_into_the_ground_bounces_up", "truth", ("AltitudeAboveCommanded",), [
        S("arm", 0.0),
        S("takeoff", 1.5, alt=nan),
        S("sticks", 0.0, main=2, x=-814, y=-120, z=215, r=75, duration=8.0, message=False),
    ]),
    # position mode taken in a 4.9 m/s climb: the reference was braked at over 1 g, the thrust fell near zero,
    # the law tilted 85 degrees and the vehicle flew 27 m sideways
    Recorded("posctl_taken_in_a_fast_climb_flies_sideways", "ekf", ("FartherThanCommanded",), [
        S("arm", 1.0),
        S("takeoff", 2.0, alt=6.0),
        S("change_alt", 2.5, up=26.0, form="long"),
        S("mission_start", 0.0, first=4),
        S("pause", 3.0, form="continue"),
        S("sticks", 4.5, main=3, x=6, y=-295, z=308, r=-111, duration=2.0, message=True),
    ]),
]
#: Recorded sequences that fail on the code as it is, and what is wrong (strict xfails: a fix shows up as XPASS).
STILL_FAILING: dict[str, str] = {}


def _recorded_params():
    out = []
    for r in RECORDED:
        marks = []
        if r.name in STILL_FAILING:
            marks.append(pytest.mark.xfail(strict=True, raises=InvariantViolation,
                                           reason=f"{', '.join(r.failures)}: {STILL_FAILING[r.name]}"))
        out.append(pytest.param(r, id=r.name, marks=marks))
    return out


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("rec", _recorded_params())
def test_recorded_sequence(rec):
    d = replay(rec.config, rec.steps, keep_going=True)
    seen = [type(e).__name__ for e in d.violations]
    new = [c for c in seen if c not in rec.failures]
    assert not new, f"{rec.name}: new failure classes {new}: " + "; ".join(map(str, d.violations))
    if d.violations:
        raise d.violations[0]


def test_the_printed_script_flies_its_sequence(tmp_path):
    steps = [S("arm", 0.0), S("takeoff", 12.0, alt=6.0),
             S("goto", 6.0, n=12.0, e=-5.0, up=8.0, speed=4.0, yaw=nan, flags=1, form="long")]
    d = replay("truth", steps)
    path = tmp_path / "test_sequence.py"
    path.write_text(script(CONFIGS["truth"], d.log, None, "short_goto"))
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=600,
                         cwd=tmp_path, env=os.environ)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("t=")]
    assert lines and "DISARMED" in lines[-1], out.stdout[-2000:]
