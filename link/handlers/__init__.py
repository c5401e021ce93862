"""The protocol parts of the adapter, one module each, every one built on a :class:`link.context.LinkContext`.

- :mod:`link.handlers.system`: HEARTBEAT, PING, TIMESYNC;
- :mod:`link.handlers.commands`: COMMAND_LONG, COMMAND_INT;
- :mod:`link.handlers.params`: the parameter protocol;
- :mod:`link.handlers.missions`: the mission protocol;
- :mod:`link.handlers.ftp`: MAVLink FTP (a NAK for every request).

Each exposes ``handle_<message>(msg, addr)`` methods; which message goes to
which is the adapter's dispatch table (:meth:`link.adapter.Adapter.dispatch_table`).
The telemetry streams are :mod:`link.streams`.
"""
