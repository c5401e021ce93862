"""The flight log: PX4's ULog files written by the controller process while it flies.

:mod:`~controller.flightlog.ulog` (the format and a file), :mod:`~controller.flightlog.topics`
(PX4 v1.15's topics and this project's), :mod:`~controller.flightlog.px4` (PX4's numbers),
:mod:`~controller.flightlog.records` (a step as PX4's fields), :mod:`~controller.flightlog.logger`
(PX4's logger: when files start and stop, the list the MAVLink log protocol serves) and
:mod:`~controller.flightlog.reader` (a ULog read back as arrays, for ``vtol-sitl log``).
"""
