"""What the other processes' comings and goings tell the ground station, and what they restart.

The zenoh side (:class:`link.remote.Remote`) reports liveliness changes of
the controller and the simulator and the simulator's state
(``SimStatusMsg``); :class:`PeerNotices` turns them into the vehicle's view
(:class:`link.vehicle.VehicleView`: SYS_STATUS health, HEARTBEAT state), into
STATUSTEXT ("controller connected", "simulator lost", "simulation
finished"...) and into what must start again: the parameter table is fetched
anew when a controller comes, the mission protocol hands its plans to a
controller that came back (:meth:`link.handlers.missions.MissionProtocol.controller_restarted`),
and the adapter stops when the simulator goes and ``--on-sim-loss exit`` says so.
"""

from __future__ import annotations

from typing import Callable

from pymavlink.dialects.v20 import common as M

from controller.model.enums import SimState
from link.vehicle import VehicleView

__all__ = ["PeerNotices"]


class PeerNotices:
    """Liveliness and simulator state -> the view, STATUSTEXT and restarts (module docstring).

    Parameters
    ----------
    view : VehicleView
    statustext : callable
        ``statustext(severity, text)``.
    on_controller : callable
        ``on_controller(back)``: a controller came (``back``: one had been seen before, it restarted).
    on_sim_lost : callable
        The simulator went away.
    """

    def __init__(self, view: VehicleView, statustext: Callable[[int, str], None], *,
                 on_controller: Callable[[bool], None], on_sim_lost: Callable[[], None]) -> None:
        self.view, self.statustext = view, statustext
        self.on_controller, self.on_sim_lost = on_controller, on_sim_lost

    def liveliness(self, changes: list[tuple[str, bool]]) -> None:
        """Apply ``(role, alive)`` changes in order."""
        v = self.view
        for role, up in changes:
            if role == "controller":
                back = up and v.controller_seen
                v.controller_alive = up
                v.controller_seen |= up
                if up:
                    self.statustext(M.MAV_SEVERITY_NOTICE, "controller connected")
                    self.on_controller(back)
                else:
                    self.statustext(M.MAV_SEVERITY_CRITICAL, "controller lost")
            elif role == "sim":
                v.sim_alive = up
                v.sim_seen |= up
                self.statustext(M.MAV_SEVERITY_NOTICE if up else M.MAV_SEVERITY_CRITICAL,
                                "simulator connected" if up else "simulator lost")
                if not up:
                    self.on_sim_lost()

    def sim_status(self, s) -> None:
        """A ``SimStatusMsg``: kept in the view; a change of state said (a test's clock standing: nothing)."""
        old = self.view.sim
        self.view.sim = s
        if SimState.PAUSED in (s.state, getattr(old, "state", None)):
            return  # a test's clock standing between its steps: nothing for a ground station to hear
        if old is None or old.state != s.state:
            if s.state == SimState.WAITING_CONTROLLER:
                self.statustext(M.MAV_SEVERITY_WARNING, "simulator waiting for the controller")
            elif s.state == SimState.FINISHED:
                self.statustext(M.MAV_SEVERITY_NOTICE, "simulation finished")
            elif old is not None:
                self.statustext(M.MAV_SEVERITY_INFO, "simulator running")
