"""A command sequence as a standalone pymavlink test: the steps' own lines, checking the invariant that failed.

Not a test module. :func:`script` is what a failing sequence prints
(``tests/command_sequences.py``): paste it into a test file, or run it with
``python``; it flies on a fresh :class:`sitl.api.Vehicle` of the same
configuration, prints the mode and position every simulated second, and
asserts the failed invariant (the altitude and distance envelope, the
estimate's bound, the ground) with the thresholds of
:mod:`sequence_driver`; every script ends with LAND, down and disarmed.
"""

from __future__ import annotations

from sequence_driver import (ACK_S, CONTACT_M, ESTIMATE_H_M, ESTIMATE_V_M, GROUND_GRACE_S, MARGIN_H_M, MARGIN_V_M,
                             SETTINGS, SETTLE_S, TOUCHDOWN_FACTOR, Config, InvariantViolation)
from sequence_steps import S, code

__all__ = ["script"]

_CHECKS = {
    "AltitudeAboveCommanded": "    assert st.altitude_m <= CEILING + {mv}, (st.t, st.altitude_m, CEILING)",
    "FartherThanCommanded": "    assert math.hypot(*st.pos_ned[:2]) <= REACH + {mh}, (st.t, st.pos_ned, REACH)",
    "EstimateOffTruth": ("    e = v.estimate\n"
                         "    if e is not None:\n"
                         "        err = e.x[0:3] - (st.pos_ned - st.vel_ned * (st.t - e.t))\n"
                         "        assert math.hypot(err[0], err[1]) <= {eh} and abs(err[2]) <= {ev}, (st.t, err)"),
    "ModeMismatch": ("    global LAST\n"
                     "    v.gcs.command_long(M.MAV_CMD_REQUEST_MESSAGE, 0, tries=1, timeout=ACK_S)  # a HEARTBEAT now\n"
                     "    hb = v.gcs.wait('HEARTBEAT', 3.0, lambda h: h.get_srcComponent() == 1)\n"
                     "    s = v.status\n"
                     "    shown = modes.unpack(hb.custom_mode)\n"
                     "    print('    HEARTBEAT', modes.NAMES.get(shown, shown), 'controller', s.mode.name)\n"
                     "    assert shown in (modes.PX4_MODE[s.mode], LAST), (st.t, shown, s.mode.name)  # or a moment late\n"
                     "    LAST = modes.PX4_MODE[s.mode]"),
    "GroundedInFlight": ("    global LAST\n"
                         "    s = v.status\n"
                         "    came_down = st.on_ground and LAST in ('HOLD', 'ORBIT', 'TAKEOFF')  # off the ground before\n"
                         "    assert not (came_down and s.armed and s.mode.name in ('HOLD', 'ORBIT', 'TAKEOFF')), "
                         "(st.t, s.mode.name)\n"
                         "    LAST = None if st.on_ground else s.mode.name"),
    "ArmedOnGround": ("    global SINCE\n"
                      "    s = v.status\n"
                      "    if st.on_ground and s.armed:\n"
                      "        SINCE = st.t if SINCE is None else SINCE\n"
                      "        limit = {after} if v.was_airborne else {before}  # PX4's land detector, 2 s more\n"
                      "        assert st.t - SINCE <= limit, (st.t, s.mode.name, 'armed on the ground since', SINCE)\n"
                      "    else:\n"
                      "        SINCE = None"),
}


def script(config: Config, log, failure: InvariantViolation | None, name: str = "sequence") -> str:
    """A standalone pymavlink test flying the logged steps (their own lines), checking the failed invariant."""
    cls = type(failure).__name__ if failure is not None else ""
    check = _CHECKS.get(cls, "").format(mv=MARGIN_V_M + (ESTIMATE_V_M if config.ekf else 0.0),
                                        mh=MARGIN_H_M + (ESTIMATE_H_M if config.ekf else 0.0),
                                        eh=ESTIMATE_H_M, ev=ESTIMATE_V_M,
                                        after=SETTINGS.touchdown_s + SETTINGS.disarm_delay + GROUND_GRACE_S,
                                        before=SETTINGS.disarm_preflight + GROUND_GRACE_S)
    out = [
        "import math, time",
        "from math import nan",
        "from pymavlink.dialects.v20 import common as M",
        "from link import modes",
        "from link.mission.item import Item",
        "from sitl.api import Vehicle",
        "",
        f"ACK_S = {ACK_S:g}",
        "CEILING = REACH = 0.0  # the highest altitude and farthest distance commanded so far (m)",
        "LAST = None  # the mode at the last check",
        "SINCE = None  # armed on the ground since (s)",
        "ACKS = []  # every final COMMAND_ACK heard",
        "",
        "",
        "def settle():  # an unacknowledged stream message reaches the controller before the clock moves",
        f"    time.sleep({SETTLE_S:g})",
        "",
        "",
        "def run(v, seconds):  # the stepped clock, 1 s at a time",
        "    while seconds > 1e-9:",
        "        st = v.run_for(min(1.0, seconds))",
        "        seconds -= 1.0",
        "        s = v.status",
        "        print(f't={st.t:6.1f} {s.mode.name:9} armed={s.armed:d} pos={st.pos_ned.round(1)}')",
        "        check(v, st)",
        "",
        "",
        "def check(v, st):",
        check or "    pass",
        "",
        "",
        f"def test_{name.replace('-', '_')}():",
        "    global CEILING, REACH",
        f"    with Vehicle({config.kwargs_code()}) as v:",
        "        g = v.gcs",
        "        HOME_AMSL = v.home.alt",
    ]
    if cls == "AckCount":
        out += ["        g.conn.message_hooks.append(lambda c, m: ACKS.append(m.command) if m.get_type() == 'COMMAND_ACK'"
                " and m.result != M.MAV_RESULT_IN_PROGRESS and m.command != M.MAV_CMD_REQUEST_MESSAGE else None)"]
    sent = 0
    for step, ceiling, reach in log:
        if cls in ("AltitudeAboveCommanded", "FartherThanCommanded"):
            out.append(f"        CEILING, REACH = {ceiling:g}, {reach:g}  # once this step is accepted")
        lines = code(step)
        out += ["        " + ln for ln in lines]
        sent += sum(ln.count(call) for ln in lines for call in ("g.command_long(", "g.command_int(", "g.set_mode_message("))
        if cls == "AckCount" and any("ack = " in ln for ln in lines):
            out.append("        assert ack is not None, 'no ack'")
        if step.wait_s > 0:
            out.append(f"        run(v, {step.wait_s:g})")
    out.append("        # every sequence ends with LAND: down and disarmed")
    out += ["        " + ln for ln in code(S("land"))]
    out += ["        for _ in range(300):",
            "            if v.state.on_ground and not v.status.armed:",
            "                break",
            "            run(v, 1.0)",
            "        assert v.state.on_ground and not v.status.armed, 'LAND did not end disarmed on the ground'",
            ]
    if cls == "AckCount":
        out += ["        g.collect(0.5)",
                f"        assert len(ACKS) == {sent + 1}, ACKS  # one COMMAND_ACK per command sent"]
    if cls == "HardTouchdown":
        out += ["        rec = v.record()  # every control period",
                "        alt, vd = -rec['pos_d'], rec['vel_d']",
                f"        hits = [k for k in range(1, len(alt)) if alt[k] <= {CONTACT_M:g} < alt[k - 1] and rec['armed'][k]]",
                "        fastest = max((max(vd[max(0, k - 25):k]) for k in hits), default=0.0)",
                f"        assert fastest <= {TOUCHDOWN_FACTOR * SETTINGS.land_speed:g}, "
                "f'touchdown at {fastest:.2f} m/s'  # 3 x MPC_LAND_SPEED"]
    out += ["",
            "",
            "if __name__ == '__main__':",
            f"    test_{name.replace('-', '_')}()",
            ""]
    return "\n".join(out)
