"""Coverage-guided fuzzing (atheris) of the adapter's MAVLink parsing and message handlers.

A bounded, separate target: run as

    python tests/fuzz_link_handlers.py -runs=50000

An in-process :class:`link.adapter.Adapter` (no zenoh: requests fail fast as
"no controller link") receives each input as a datagram. Inputs are either
raw bytes, or a well-formed frame of one of the handled messages packed by
pymavlink from fuzzer-chosen field values (NaN, inf, huge, negative...), so
the handlers themselves are explored, not just the parser; mission types and
mission item commands are drawn from the vehicle's (mission, fence, rally
points) half the time. A handler that
raises (the adapter catches, counts and logs it) is turned back into a crash
for the fuzzer. Exit status 0 when the runs finish clean.
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import atheris  # noqa: E402

# Third-party modules are imported first so instrument_imports() covers only link.* and controller.*
# (instrumenting numpy and pymavlink as well costs about two minutes of start-up and finds nothing of ours).
import hashlib, json, selectors, socket  # noqa: E401,E402,F401
import numba  # noqa: E402,F401
import numpy  # noqa: E402,F401
from pymavlink.dialects.v20 import common as _common  # noqa: E402,F401

with atheris.instrument_imports():
    from link import adapter as _adapter  # noqa: F401
    from link import context, mission  # noqa: F401
    from link.mission import files  # noqa: F401
    from link import attitude, dialect  # noqa: F401
    from link.handlers import commands, ftp, logs, missions, params, setpoints, system  # noqa: F401
    from link.mission import checks, convert, item, mapping, plans, store  # noqa: F401
    from link.streams import messages, scheduler  # noqa: F401
from pymavlink.dialects.v20 import common as M  # noqa: E402

from link.adapter import Adapter  # noqa: E402
from link.config import Endpoint, LinkConfig  # noqa: E402

_INT = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
        "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
        "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255)}

MISSION_TYPES = [0, 1, 2, 255]
#: Mission, fence and rally commands (the mission kinds, the payload items flown past, fence items, a rally point).
ITEM_COMMANDS = sorted(set(mapping.KIND_OF_COMMAND) | set(mapping.FENCE_COMMANDS) | {mapping.RALLY_COMMAND})

ADAPTER = Adapter(LinkConfig(mavlink=Endpoint("udpin", "127.0.0.1", 0)))
#: Every message the adapter has a handler for (its dispatch table: a new handler is fuzzed without being named here).
HANDLED = sorted(mid for mid, cls in M.mavlink_map.items() if cls.msgname in ADAPTER.dispatch_table())
GCS = M.MAVLink(None, 255, 190)


def frame(fdp: atheris.FuzzedDataProvider) -> bytes:
    cls = M.mavlink_map[HANDLED[fdp.ConsumeIntInRange(0, len(HANDLED) - 1)]]
    alens = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        n = alens[name]
        if name in ("target_system", "target_component"):
            args.append(1 if fdp.ConsumeBool() else fdp.ConsumeIntInRange(0, 255))
        elif name == "mission_type" and fdp.ConsumeBool():
            args.append(fdp.PickValueInList(MISSION_TYPES))  # mission, fence, rally, all
        elif name == "command" and cls.msgname.startswith("MISSION_ITEM") and fdp.ConsumeBool():
            args.append(fdp.PickValueInList(ITEM_COMMANDS))
        elif ftype == "char":
            args.append(fdp.ConsumeBytes(n))
        elif ftype in ("float", "double"):
            vals = [fdp.ConsumeRegularFloat() if fdp.ConsumeBool() else fdp.ConsumeFloat() for _ in range(max(n, 1))]
            args.append(vals if n else vals[0])
        else:
            lo, hi = _INT[ftype]
            vals = [fdp.ConsumeIntInRange(lo, hi) for _ in range(max(n, 1))]
            args.append(vals if n else vals[0])
    try:
        return cls(*args).pack(GCS)
    except Exception:  # a float pymavlink cannot pack as float32 (overflow): not a frame a peer can send
        return b""


def one_input(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    raw = fdp.ConsumeBool()
    payload = fdp.ConsumeBytes(fdp.remaining_bytes()) if raw else frame(fdp)
    before = ADAPTER.stats.handler_errors
    ADAPTER.handle_datagram(payload, ("127.0.0.1", 9999))
    ADAPTER.service(time.monotonic())
    if ADAPTER.stats.handler_errors != before:
        raise RuntimeError(f"a handler raised on {payload!r}")


if __name__ == "__main__":
    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()
