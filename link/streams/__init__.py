"""The telemetry streams: :mod:`link.streams.messages` builds them, :mod:`link.streams.scheduler` times them."""
