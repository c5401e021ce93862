"""What ``python -m link`` is told on its command line: :class:`LinkConfig` and its endpoints.

Parsed by :mod:`link.__main__`; read by the adapter and, through
:class:`link.context.LinkContext`, by every protocol part. A bad value is a
:class:`ConfigError`: one line for the user, exit status 2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as M

from controller.model.home import DEFAULT_HOME
from link.geodesy import Home

__all__ = ["ConfigError", "Endpoint", "LinkConfig", "parse_hostport"]


class ConfigError(ValueError):
    """A bad command-line value (one clear line for the user)."""


def parse_hostport(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); ``what`` names the option in the error."""
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise ConfigError(f"{what} {text!r}: expected HOST:PORT")
    try:
        p = int(port)
    except ValueError as exc:
        raise ConfigError(f"{what} {text!r}: port is not a number") from exc
    if not 0 <= p <= 65535:
        raise ConfigError(f"{what} {text!r}: port out of range")
    return host, p


@dataclass(frozen=True)
class Endpoint:
    """``udpin:HOST:PORT`` (listen there, answer peers) or ``udpout:HOST:PORT`` (send there)."""

    kind: str  # "udpin" | "udpout"
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> "Endpoint":
        kind, sep, rest = text.partition(":")
        if not sep:
            raise ConfigError(f"MAVLink endpoint {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
        kind = {"udp": "udpout", "udpout": "udpout", "udpin": "udpin"}.get(kind.lower())
        if kind is None:
            raise ConfigError(f"MAVLink endpoint {text!r}: only udpin: and udpout: (udp:) are supported")
        host, port = parse_hostport(rest, "MAVLink endpoint")
        return cls(kind, host, port)


@dataclass(frozen=True)
class LinkConfig:
    """Everything the adapter is told on the command line.

    What a mission may ask for (range, ceiling, speeds, hold times) is not
    here: it is the vehicle's, :data:`controller.autopilot.mission.capability.CAPABILITY`.
    """

    mavlink: Endpoint = Endpoint("udpout", "127.0.0.1", 14550)
    outs: tuple[tuple[str, int], ...] = ()  # extra udpout targets
    bind: str = "127.0.0.1"  # local address in udpout mode (loopback unless told otherwise)
    bind_port: int = 0  # local port in udpout mode (0: any)
    sysid: int = 1
    compid: int = M.MAV_COMP_ID_AUTOPILOT1
    vehicle: str = "1"  # zenoh key chunk: vtol/<vehicle>/...
    home: Home = field(default_factory=lambda: Home(*DEFAULT_HOME))
    tlog: str | None = None
    tlog_max_bytes: int = 512 * 1024 * 1024
    signing_key: bytes | None = None  # 32-byte MAVLink 2 secret key
    signing_state: str | None = None  # file keeping the signing clock and stream table (None: in memory only)
    request_timeout: float = 2.0  # s, zenoh query to the controller
    thrust_max: float = 100.0  # N, for VFR_HUD throttle percent
    cruise_speed: float = 0.0  # m/s, mission speed until a DO_CHANGE_SPEED item (0: the controller's MPC_XY_CRUISE)
    mission_store: str | None = None  # JSON file keeping the accepted mission across adapter restarts
    mode_statustext: bool = False  # STATUSTEXT on mode changes seen in the status (the controller's events say so)
    on_sim_loss: str = "wait"  # "wait" for a simulator to come back, or "exit" (status 3) when it goes away
