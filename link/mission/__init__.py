"""Missions on the link side: the one item type, the MAVLink numbers of the capability, conversion, the store.

- :mod:`link.mission.item`: :class:`~link.mission.item.Item`, what every part holds;
- :mod:`link.mission.mapping`: MAV_CMD <-> ItemKind, MAV_FRAME <-> Frame;
- :mod:`link.mission.checks`: one item against the capability table;
- :mod:`link.mission.convert`: a whole mission to the controller's items (range, ceiling);
- :mod:`link.mission.store`: the accepted mission and its file.

The protocol that moves missions is :mod:`link.handlers.missions`; files
are :mod:`link.mission.files`.
"""
