"""The public Python API: a simulated vehicle (or several) under a test's control.

::

    from sitl.api import Vehicle, landed, spiral_mission

    with Vehicle(spiral_mission()) as v:        # simulator, controller, MAVLink adapter, in lockstep
        v.upload_mission()                      # over MAVLink, while the clock stands still
        v.start_mission()                       # arm, MISSION_START
        v.run_until(landed, sim_timeout=300)    # the simulator runs only inside run_for / run_until
        assert max(v.figures().rms_m) < 0.05

A :class:`Vehicle` starts the three processes (:class:`sitl.runtime.launcher.Stack`)
with ports, a zenoh key prefix and a folder of its own, so many run side by
side (pytest-xdist, several vehicles in one test) with no crosstalk. Two clocks:

- **stepped** (``speed=None``, the default): the simulator's clock stands still
  (the lockstep gate, :mod:`sitl.runtime.lockstep`) except inside
  :meth:`Vehicle.run_for` and :meth:`Vehicle.run_until`. Whatever the test does
  between them over MAVLink (``v.gcs``, a pymavlink
  :class:`~link.gcs.GroundStation`, or MAVSDK at :attr:`Vehicle.mavsdk_address`)
  reaches the vehicle at the same simulated time whatever the wall clock or
  the machine's load, so the flight is the same bit for bit. Acknowledged
  exchanges (uploads, commands, parameters) are complete when their answer
  comes; a stream sent without an answer (MANUAL_CONTROL, offboard setpoints)
  is applied at the step it reaches the controller, which a stepped test
  should not count on;
- **free-running** (``speed=N``: N times the wall clock, 0 as fast as lockstep
  allows): for scripts that sleep on the wall clock (MAVSDK's own timers);
  ``run_for`` and ``run_until`` then only wait.

What a test reads: :attr:`Vehicle.state` (the simulator's true state, exact at
a standing clock), :attr:`Vehicle.status` (the controller's
:class:`~controller.transport.wire.StatusMsg` of that step, asked for at each read),
:attr:`Vehicle.events` (every event line of simulator and controller),
:attr:`Vehicle.estimate` (what the estimator believes, when the controller flies on one),
:attr:`Vehicle.tlog` and :attr:`Vehicle.gcs_tlog`, :attr:`Vehicle.ulog` (the PX4
ULog flight log of the whole run, ``flight.ulg``, written as it flies:
:mod:`controller.flightlog`), and :meth:`Vehicle.record` (the full-rate
record so far, :mod:`sitl.report`) with :meth:`Vehicle.figures`.
Predicates for :meth:`Vehicle.run_until` take the vehicle: :func:`landed`,
:func:`airborne`, :func:`mission_done`, or any function or lambda (a
predicate that reads MAVLink messages is judged when they happen to come, so
it is not deterministic: use ``state`` and ``status``).

Bad use is one :class:`VehicleError` naming the thing (a mission file that
does not parse, a controller that does not exist, a port in use, a predicate
that never held), raised after everything started is stopped and the
temporary folder removed. :meth:`Vehicle.close` (or leaving the ``with``)
stops the processes (the adapter, the controller, the simulator, each
SIGTERM then SIGKILL), writes the full-rate record into the artifacts
folder when it is kept, and removes a temporary folder.

:class:`Fleet` is several vehicles with one clock: ``run_for`` runs them all.

The package: :mod:`~sitl.api.options` (:class:`VehicleOptions`, every option
checked), :mod:`~sitl.api.vehicle`, :mod:`~sitl.api.fleet`,
:mod:`~sitl.api.state` (:class:`TrueState`), :mod:`~sitl.api.predicates`,
:mod:`~sitl.api.errors`; every public name is importable from ``sitl.api``.
"""

from link.mission.files import Mission, read_mission
from link.spiral_mission import SpiralMissionSpec, spiral_mission
from sitl.api.errors import ConditionTimeout, VehicleError
from sitl.api.fleet import Fleet
from sitl.api.options import VehicleOptions, controller_names
from sitl.api.predicates import airborne, landed, mission_done
from sitl.api.state import AIRBORNE_M, CONTROL_DT_S, TrueState
from sitl.api.vehicle import PendingRun, Vehicle

__all__ = [
    "Vehicle", "Fleet", "VehicleOptions", "PendingRun", "VehicleError", "ConditionTimeout", "TrueState", "landed",
    "airborne", "mission_done", "controller_names", "CONTROL_DT_S", "AIRBORNE_M", "Mission", "read_mission",
    "spiral_mission", "SpiralMissionSpec",
]
