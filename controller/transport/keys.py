"""Zenoh key expressions of one vehicle: ``vtol/<vehicle>/...``, and which process may write each.

:data:`PUBLISHERS`, :data:`ANSWERERS` and :data:`QUERIERS` say, for every key
below ``vtol/<vehicle>/``, which role (``sim``, ``controller``, ``link``) may
put on it, answer queries on it and send queries to it; a liveliness token
``alive/<role>`` belongs to that role alone. It is what each process does
today and the source of zenoh's access-control list
(:func:`controller.transport.access.acl_config`), so a key added here
without an entry there is caught by ``tests/test_access.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Keys", "PUBLISHERS", "ANSWERERS", "QUERIERS", "TOKEN_ROLES"]

#: key leaf -> the roles that put on it.
PUBLISHERS: dict[str, tuple[str, ...]] = {
    "state": ("sim",),
    "command": ("controller",),
    "telemetry": ("sim",),
    "status": ("controller",),
    "sim": ("sim",),
    "event": ("sim", "controller", "link"),
    "setpoint": ("link",),
    "battery": ("sim",),
    "estimate": ("controller",),
}
#: queryable key leaf -> the role that answers (declares the queryable, replies).
ANSWERERS: dict[str, tuple[str, ...]] = {"request": ("controller",), "sim_params": ("sim",), "clock": ("sim",)}
#: queryable key leaf -> the roles that query it.
#: (``operator``: what runs the stack, the launcher and :class:`sitl.api.Vehicle`: the clock, status and flush)
QUERIERS: dict[str, tuple[str, ...]] = {"request": ("link", "operator"), "sim_params": ("link",), "clock": ("operator",)}
#: the roles that hold a liveliness token ``alive/<role>``.
TOKEN_ROLES = ("sim", "controller", "link")


@dataclass(frozen=True)
class Keys:
    """Key expressions of one vehicle, all under ``vtol/<vehicle>/``."""

    vehicle: str = "1"

    def __post_init__(self) -> None:
        if not self.vehicle or any(c in self.vehicle for c in "/*$?#"):
            raise ValueError(f"vehicle id {self.vehicle!r} must be a plain key chunk")

    @property
    def prefix(self) -> str:
        return f"vtol/{self.vehicle}"

    @property
    def state(self) -> str:  # sim -> controller, link: StateMsg every control period
        return f"{self.prefix}/state"

    @property
    def command(self) -> str:  # controller -> sim: CommandMsg for the same seq
        return f"{self.prefix}/command"

    @property
    def telemetry(self) -> str:  # sim -> link: StateMsg, decimated to at most 100 Hz of wall time
        return f"{self.prefix}/telemetry"

    @property
    def status(self) -> str:  # controller -> link: StatusMsg (decimated)
        return f"{self.prefix}/status"

    @property
    def sim(self) -> str:  # sim -> link: SimStatusMsg (about 2 Hz wall clock)
        return f"{self.prefix}/sim"

    @property
    def event(self) -> str:  # any -> link: EventMsg (STATUSTEXT)
        return f"{self.prefix}/event"

    @property
    def request(self) -> str:  # link -> controller queryable: commands, missions, params
        return f"{self.prefix}/request"

    @property
    def setpoint(self) -> str:  # link -> controller: ManualControlMsg (and offboard setpoints), as they come
        return f"{self.prefix}/setpoint"

    @property
    def battery(self) -> str:  # sim -> controller, link: BatteryMsg every 0.1 s simulated
        return f"{self.prefix}/battery"

    @property
    def sim_params(self) -> str:  # link -> sim queryable: ParamRequest for the simulator's settings (SIM_*, BAT_*)
        return f"{self.prefix}/sim_params"

    @property
    def clock(self) -> str:  # harness -> sim queryable: ClockRequest -> ClockReply, FlushRequest -> Reply
        return f"{self.prefix}/clock"

    @property
    def estimate(self) -> str:  # controller -> link: EstimatorStatusMsg (decimated), when it flies on an estimator
        return f"{self.prefix}/estimate"

    def alive(self, role: str) -> str:  # liveliness tokens: sim, controller, link
        return f"{self.prefix}/alive/{role}"

