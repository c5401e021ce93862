"""The flight log: PX4's ULog files written by the controller process while it flies.

:mod:`~controller.flightlog.ulog` (the format and a file), :mod:`~controller.flightlog.topics`
(PX4 v1.15's topics and this project's), :mod:`~controller.flightlog.px4` (PX4's numbers),
:mod:`~controller.flightlog.records` (the records packed into the pending buffer),
:mod:`~controller.flightlog.writers` (what each topic is made of at a step),
:mod:`~controller.flightlog.logger` (PX4's logger: the step, when files start and stop),
:mod:`~controller.flightlog.store` (the logs on disk, the list the MAVLink log protocol serves) and
:mod:`~controller.flightlog.reader` (a ULog read back as arrays, for ``vtol-sitl log``).
"""
