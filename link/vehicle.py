"""What the adapter knows about the vehicle: the latest state, status and health, as MAVLink sees it.

Filled from zenoh by the adapter; read by telemetry and the handlers. The
plant state arrives at the control rate (500 Hz simulated, faster in
lockstep), only the latest is kept. Derived quantities (Euler angles,
quaternion, geodetic position) are computed on demand, at telemetry rate.

When the controller flies on an estimator it reports the estimate
(``EstimatorStatusMsg``): position, velocity, attitude and rates then come
from the estimate, as on a real vehicle, while it is fresh; otherwise from
the simulator's state. With sensors the state carries the latest samples
(:attr:`VehicleView.meas`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller.transport import wire
from controller.model.enums import Mode, SimState
from controller.model.state import OMEGA, POS, SIGMA, THRUST, VEL
from link import attitude
from link.geodesy import Home

__all__ = ["VehicleView", "STATE_STALE_S"]

#: A state older than this (wall clock) counts as stale for health reporting.
STATE_STALE_S = 1.0


class VehicleView:
    """Latest vehicle data, with MAVLink-flavoured accessors."""

    def __init__(self, home: Home) -> None:
        self.home = home
        self.state: wire.StateMsg | None = None
        self.state_rx = 0.0  # monotonic time of the last state
        self.status: wire.StatusMsg | None = None
        self.status_rx = 0.0
        self.sim: wire.SimStatusMsg | None = None
        self.battery: wire.BatteryMsg | None = None  # the simulated pack, as last published
        self.estimate: wire.EstimatorStatusMsg | None = None
        self.estimate_rx = 0.0
        self.controller_alive = False
        self.sim_alive = False
        self.controller_seen = False
        self.sim_seen = False
        self.boot = time.monotonic()

    # ---------------------------------------------------------------- updates
    def set_state(self, msg: wire.StateMsg) -> None:
        self.state = msg
        self.state_rx = time.monotonic()

    def set_estimate(self, msg: wire.EstimatorStatusMsg) -> None:
        self.estimate = msg
        self.estimate_rx = time.monotonic()

    def estimate_fresh(self) -> bool:
        return self.estimate is not None and time.monotonic() - self.estimate_rx < STATE_STALE_S

    @property
    def meas(self) -> np.ndarray | None:
        """The sensor samples the latest state carried (controller.model.measurements), or None."""
        return getattr(self.state, "meas", None)

    def _nav_source(self) -> wire.EstimatorStatusMsg | wire.StateMsg | None:
        """What position, velocity, attitude and rates are read from: the fresh estimate, else the state."""
        return self.estimate if self.estimate_fresh() else self.state

    def _nav(self) -> np.ndarray | None:
        src = self._nav_source()
        return src.x if src is not None else None

    def set_status(self, msg: wire.StatusMsg) -> None:
        self.status = msg
        self.status_rx = time.monotonic()

    # ---------------------------------------------------------------- queries
    @property
    def mode(self) -> Mode:
        return self.status.mode if self.status is not None else Mode.DISARMED

    @property
    def armed(self) -> bool:
        return bool(self.status.armed) if self.status is not None else False

    @property
    def on_ground(self) -> bool | None:
        return None if self.state is None else bool(self.state.on_ground)

    def state_fresh(self) -> bool:
        """A state came within :data:`STATE_STALE_S` (wall), or the simulator's clock stands at the last one."""
        if self.state is None:
            return False
        if self.sim is not None and self.sim.state == SimState.PAUSED:
            return True
        return time.monotonic() - self.state_rx < STATE_STALE_S

    def time_boot_ms(self) -> int:
        """Simulated time in ms when there is a state (so a tlog lines up with the flight), else uptime."""
        return self._boot_ms(self.state)

    def nav_time_boot_ms(self) -> int:
        """The simulated time in ms of what position, velocity, attitude and rates are read from.

        The estimate comes at the status rate (at most 50 Hz of wall time), the state at every step: in a
        fast lockstep the estimate can be 0.2 s of simulated time older than the state. As PX4 stamps
        LOCAL_POSITION_NED, ATTITUDE and GLOBAL_POSITION_INT with their own sample's timestamp, so does this.
        """
        return self._boot_ms(self._nav_source())

    def _time_s(self, msg) -> float:
        """``msg.t`` (s, simulated; not before 0), or the uptime without a message."""
        return max(msg.t if msg is not None else time.monotonic() - self.boot, 0.0)

    def _boot_ms(self, msg) -> int:
        """:meth:`_time_s` in ms, clamped to ``time_boot_ms``'s uint32."""
        return int(min(self._time_s(msg) * 1000.0, 2**32 - 1))

    def time_usec(self) -> int:
        return int(min(self._time_s(self.state) * 1e6, 2**63 - 1))

    def pos_ned(self) -> np.ndarray:
        x = self._nav()
        return x[POS] if x is not None else np.zeros(3)

    def vel_ned(self) -> np.ndarray:
        x = self._nav()
        return x[VEL] if x is not None else np.zeros(3)

    def omega_body(self) -> np.ndarray:
        x = self._nav()
        return x[OMEGA] if x is not None else np.zeros(3)

    def thrust_n(self) -> float:
        return float(self.state.x[THRUST]) if self.state is not None else 0.0

    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw (rad)."""
        x = self._nav()
        if x is None:
            return np.zeros(3)
        return attitude.euler(x[SIGMA])

    def quaternion(self) -> list[float]:
        """[w, x, y, z], body FRD -> NED (MAVLink's convention)."""
        x = self._nav()
        if x is None:
            return [1.0, 0.0, 0.0, 0.0]
        q = attitude.quaternion(x[SIGMA])
        return [float(v) for v in q]

    def geodetic(self) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of the vehicle."""
        n, e, d = (float(v) for v in self.pos_ned())
        return self.home.to_geodetic(n, e, d)

    def heading_deg(self) -> float:
        return math.degrees(float(self.euler()[2])) % 360.0
