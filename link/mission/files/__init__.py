"""Mission files: QGC WPL 110 (``.waypoints``) and QGroundControl ``.plan`` JSON, with a plan's fence and rally points.

Both formats are read to, and written from, one model
(:mod:`~link.mission.files.model`): a :class:`Mission` is a :class:`Home`
(the position the file states the mission is planned about), a tuple of
:class:`link.mission.item.Item` (command, frame, param1..4, latitude/x,
longitude/y, altitude/z: the link's one mission item type) and, from a
``.plan``, the fence and rally points as the items a ground station uploads
for mission types FENCE and RALLY.

- :mod:`~link.mission.files.wpl`: ``.waypoints`` (QGC WPL 110);
- :mod:`~link.mission.files.qgc_plan`: ``.plan``, its fence and rally points in
  :mod:`~link.mission.files.plan_fence`;
- :mod:`~link.mission.files.flyable`: :func:`check_flyable`, the capability table's
  answer (:func:`link.mission.checks.check_item`, ``check_fence_item``, ``check_rally_item``);
- :mod:`~link.mission.files.paths`: :func:`read_mission`, :func:`write_mission` by path.

Command and frame numbers are pymavlink's (``MAV_CMD_*``, ``MAV_FRAME_*``: the
same numbers as ``mavutil.mavlink``). Nothing here depends on the wire schema
or the simulator.
"""

from link.mission.files.flyable import check_flyable
from link.mission.files.model import DEFAULT_HOME, Home, Mission, MissionFileError
from link.mission.files.paths import FORMATS, read_mission, write_mission
from link.mission.files.qgc_plan import parse_plan, plan_dict, plan_text
from link.mission.files.wpl import parse_waypoints, waypoints_text

__all__ = [
    "MissionFileError", "Home", "DEFAULT_HOME", "Mission", "FORMATS",
    "read_mission", "write_mission", "parse_waypoints", "waypoints_text", "parse_plan", "plan_dict", "plan_text",
    "check_flyable",
]
