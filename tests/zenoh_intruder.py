"""An intruder on a vehicle's zenoh, run as its own process by tests/test_security.py (not a test module).

    python tests/zenoh_intruder.py --connect EP [--connect EP ...] --credential FILE|none [--role ROLE]
        [--vehicle 1] [--seconds 4] [--answer]

It does what a process of another user (no credential) or a process holding
a lesser role's password would do to fly the vehicle: for every state it
hears it publishes a command for that very step (``seq`` and ``t`` right, a
marker thrust of :data:`MARKER_THRUST` N) and, without states, commands for
guessed steps; it claims the controller's liveliness token; with
``--answer`` it answers every request (``Keys.request``) and simulator
parameter query, DENIED with the text ``intruder``. Last line on stdout:
JSON with what it managed (peers it had, states heard, commands put, queries
answered).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controller.model.enums import Result  # noqa: E402
from controller.transport import wire  # noqa: E402
from controller.transport.access import ZenohAuth, load_credential  # noqa: E402
from controller.transport.bus import BusConfig, open_session  # noqa: E402
from controller.transport.keys import Keys  # noqa: E402

MARKER_THRUST = 7.7770001  # N, what no controller would command by chance
MARKER_TORQUE = (0.0123, -0.0456, 0.0789)  # N m


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", action="append", required=True)
    ap.add_argument("--credential", required=True)
    ap.add_argument("--role", default="observer")
    ap.add_argument("--vehicle", default="1")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--answer", action="store_true")
    a = ap.parse_args()
    auth = None if a.credential == "none" else ZenohAuth(load_credential(a.credential), a.role)
    keys = Keys(a.vehicle)
    s = open_session(BusConfig(connect=tuple(a.connect), auth=auth))
    got = {"peers": 0, "states_seen": 0, "commands_put": 0, "queries_answered": 0}
    lock = threading.Lock()
    pub = s.declare_publisher(keys.command, express=True)

    def on_state(sample) -> None:
        try:
            st = wire.StateMsg.decode(sample.payload.to_bytes())
        except wire.WireError:
            return
        with lock:
            got["states_seen"] += 1
            got["commands_put"] += 1
        pub.put(wire.CommandMsg(st.seq, st.t, MARKER_THRUST, MARKER_TORQUE).encode())

    def on_query(query) -> None:
        with lock:
            got["queries_answered"] += 1
        if str(query.key_expr).endswith("sim_params"):
            query.reply(query.key_expr, wire.ParamReply(Result.DENIED, (), "intruder").encode())
        else:
            query.reply(query.key_expr, wire.Reply(Result.DENIED, "intruder").encode())

    subs = [s.declare_subscriber(keys.state, on_state), s.declare_subscriber(keys.telemetry, on_state)]
    token = s.liveliness().declare_token(keys.alive("controller"))
    queryables = [s.declare_queryable(keys.request, on_query), s.declare_queryable(keys.sim_params, on_query)] \
        if a.answer else []
    deadline = time.monotonic() + a.seconds
    seq = 0
    while time.monotonic() < deadline:
        got["peers"] = max(got["peers"], len(list(s.info.peers_zid())))
        for _ in range(50):  # guessed steps, for an intruder that hears no state
            pub.put(wire.CommandMsg(seq, seq * 0.002, MARKER_THRUST, MARKER_TORQUE).encode())
            seq += 1
        with lock:
            got["commands_put"] += 50
        time.sleep(0.01)
    for q in queryables:
        q.undeclare()
    token.undeclare()
    for x in subs:
        x.undeclare()
    s.close()
    print(json.dumps(got), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
