"""The MAVLink adapter: a UDP endpoint that makes the simulated vehicle look like an autopilot.

One thread, one ``select`` loop, non-blocking sockets. Datagrams are parsed
by pymavlink (a parser per remote address, reset after every datagram since
a UDP datagram carries whole frames); every well-formed message is recorded
to the tlog and dispatched to the one handler for its type, by the table of
:meth:`Adapter.dispatch_table` (PX4's mavlink receiver is the model: one
``handle_<message>`` per message). The handlers live in the protocol parts
(:mod:`link.handlers`, :mod:`link.streams`), each built here on a
:class:`link.context.LinkContext` and given the few services of the other
parts it needs as explicit callables. Everything sent goes through :meth:`Adapter.send`, which packs
with pymavlink (signing when a key is set), records and transmits to every
endpoint: the fixed ``udpout`` target, the ``--out`` targets, and every peer
that talked to us lately (at most :data:`MAX_PEERS`).

Nothing a client sends can crash the loop or make it grow: garbage, bad CRCs,
unknown ids and bad signatures are counted and dropped; an exception in a
handler is logged (rate-limited) and the loop goes on; parsers, peers, the
tlog and requests in flight are all bounded.
"""

from __future__ import annotations

import collections
import logging
import select
import socket
import time
import traceback
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as M

from controller.model.enums import SimState
from controller.transport.keys import Keys
from link import modes
from link.config import ConfigError, LinkConfig
from link.context import Address, Handler, LinkContext, RateLimitedLog
from link.handlers.commands import Commands
from link.handlers.ftp import Ftp
from link.handlers.missions import MissionProtocol
from link.handlers.params import Params
from link.handlers.system import System
from link.streams.messages import StreamMessages
from link.streams.scheduler import Streams
from link.tlog import TlogWriter
from link.vehicle import VehicleView

__all__ = ["Adapter", "Stats", "MAX_PEERS"]

log = logging.getLogger("link")

MAX_PEERS = 8  # remembered ground stations (answered without being configured)
PEER_TIMEOUT_S = 60.0  # a peer silent this long is forgotten
MAX_PARSERS = 64  # per-address parsers (LRU)
MAX_DATAGRAMS_PER_WAKE = 256  # then service timers, so a flood cannot starve telemetry
LOOP_MAX_SLEEP_S = 0.02  # zenoh input is polled at least this often
SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing timestamps count 10 us from here


@dataclass
class Stats:
    """What the adapter counted (logged at exit; SYS_STATUS reports ``bad_frames``)."""

    datagrams: int = 0
    messages: int = 0
    bad_frames: int = 0  # garbage, bad CRC, bad length
    rejected_signature: int = 0  # unsigned or wrongly signed while signing is on
    unknown_ids: int = 0
    foreign_target: int = 0  # addressed to another system/component
    handler_errors: int = 0
    sent: int = 0
    send_errors: int = 0


class Adapter:
    """The MAVLink endpoint of one vehicle."""

    def __init__(self, cfg: LinkConfig, remote=None) -> None:
        self.cfg = cfg
        self.remote = remote  # link.remote.Remote or None (no zenoh: nothing to control)
        self.keys = Keys(cfg.vehicle)
        self.view = VehicleView(cfg.home)
        self.stats = Stats()
        self.rlog = RateLimitedLog()
        self.tlog = TlogWriter(cfg.tlog, cfg.tlog_max_bytes) if cfg.tlog else None
        self._stop = False
        self.exit_code = 0  # 3: stopped because the simulator went away (--on-sim-loss exit)

        # Sockets.
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:  # room for bursts (the kernel caps it at net.core.rmem_max)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        except OSError:
            pass
        try:
            if cfg.mavlink.kind == "udpin":
                self.sock.bind((cfg.mavlink.host, cfg.mavlink.port))
                self.targets: list[tuple[str, int]] = []
            else:
                self.sock.bind((cfg.bind, cfg.bind_port))
                self.targets = [self._resolve(cfg.mavlink.host, cfg.mavlink.port)]
        except OSError as exc:
            self.sock.close()
            where = (cfg.mavlink.host, cfg.mavlink.port) if cfg.mavlink.kind == "udpin" else (cfg.bind, cfg.bind_port)
            raise ConfigError(f"cannot bind UDP {where[0]}:{where[1]}: {exc.strerror or exc}") from exc
        self.targets += [self._resolve(h, p) for h, p in cfg.outs]
        self.local_address = self.sock.getsockname()
        self.peers: collections.OrderedDict[tuple[str, int], float] = collections.OrderedDict()
        self._parsers: collections.OrderedDict[tuple[str, int], M.MAVLink] = collections.OrderedDict()

        # The encoder: pymavlink packs (and signs) into self.write.
        self.mav = M.MAVLink(self, srcSystem=cfg.sysid, srcComponent=cfg.compid)
        self.mav.robust_parsing = True
        if cfg.signing_key is not None:
            self.mav.signing.secret_key = cfg.signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = self._signing_now()
        self._out_frames: list[bytes] = []
        self._statustext_id = 0
        self._statustext_budget = 20.0  # token bucket: STATUSTEXT per second, burst 20
        self._statustext_t = time.monotonic()

        # The protocol parts, and the services they give one another.
        ctx = LinkContext(cfg=cfg, mav=self.mav, send=self.send, statustext=self.statustext, view=self.view,
                          remote=remote, rlog=self.rlog, send_stream=self._send_stream)
        self.system = System(ctx)
        self.missions = MissionProtocol(ctx)
        self.streams = Streams(ctx, StreamMessages(ctx, mission_current=self.missions.current_for_telemetry,
                                                   link_errors=lambda: self.stats.bad_frames))
        self.commands = Commands(ctx, seq_to_index=self.missions.seq_to_index,
                                 set_interval=self.streams.set_interval, get_interval_us=self.streams.get_interval_us)
        self.params = Params(ctx)
        self.ftp = Ftp(ctx)
        self.handlers = self.dispatch_table()

    def dispatch_table(self) -> dict[str, Handler]:
        """MAVLink message name -> its handler: every message the vehicle answers, in one place."""
        system, commands, params, missions = self.system, self.commands, self.params, self.missions
        return {
            "HEARTBEAT": system.handle_heartbeat,
            "PING": system.handle_ping,
            "TIMESYNC": system.handle_timesync,
            "COMMAND_LONG": commands.handle_command_long,
            "COMMAND_INT": commands.handle_command_int,
            "PARAM_REQUEST_LIST": params.handle_param_request_list,
            "PARAM_REQUEST_READ": params.handle_param_request_read,
            "PARAM_SET": params.handle_param_set,
            "MISSION_COUNT": missions.handle_mission_count,
            "MISSION_ITEM_INT": missions.handle_mission_item_int,
            "MISSION_ITEM": missions.handle_mission_item,
            "MISSION_ACK": missions.handle_mission_ack,
            "MISSION_REQUEST_LIST": missions.handle_mission_request_list,
            "MISSION_REQUEST_INT": missions.handle_mission_request_int,
            "MISSION_REQUEST": missions.handle_mission_request,
            "MISSION_CLEAR_ALL": missions.handle_mission_clear_all,
            "MISSION_WRITE_PARTIAL_LIST": missions.handle_mission_write_partial_list,
            "MISSION_SET_CURRENT": missions.handle_mission_set_current,
            "REQUEST_DATA_STREAM": self.streams.handle_request_data_stream,
            "FILE_TRANSFER_PROTOCOL": self.ftp.handle_file_transfer_protocol,
        }

    # -------------------------------------------------------------- plumbing
    @staticmethod
    def _resolve(host: str, port: int) -> tuple[str, int]:
        try:
            return socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4][:2]
        except OSError as exc:
            raise ConfigError(f"cannot resolve {host}:{port}: {exc}") from exc

    @staticmethod
    def _signing_now() -> int:
        return int((time.time() - SIGNING_EPOCH) * 1e5)

    def write(self, buf: bytes) -> None:
        """pymavlink's file interface: one packed frame."""
        self._out_frames.append(bytes(buf))

    def send(self, msg) -> None:
        """Pack ``msg`` (pymavlink message), record it and send it to every endpoint."""
        try:
            self.mav.send(msg)
        except Exception as exc:  # a field out of range for its type: a bug, not a crash
            self.stats.handler_errors += 1
            self.rlog("pack-" + msg.get_type(), logging.ERROR, "cannot pack %s: %s", msg.get_type(), exc)
            self._out_frames.clear()
            return
        frames, self._out_frames = self._out_frames, []
        dests = list(dict.fromkeys(self.targets + list(self.peers)))
        for frame in frames:
            if self.tlog is not None:
                self.tlog.write(frame)
            for d in dests:
                try:
                    self.sock.sendto(frame, d)
                    self.stats.sent += 1
                except OSError as exc:  # refused, unreachable, buffer full: drop, never block
                    self.stats.send_errors += 1
                    self.rlog("send", logging.DEBUG, "sendto %s: %s", d, exc)

    def _send_stream(self, name: str) -> bool:
        return self.streams.send_now(name)

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT (chunked with an id when longer than 50 bytes), rate-limited against floods."""
        now = time.monotonic()
        self._statustext_budget = min(20.0, self._statustext_budget + (now - self._statustext_t) * 20.0)
        self._statustext_t = now
        if self._statustext_budget < 1.0:
            self.rlog("statustext", logging.WARNING, "STATUSTEXT suppressed: %s", text)
            return
        self._statustext_budget -= 1.0
        log.info("STATUSTEXT %d: %s", severity, text)
        data = text.encode("utf-8", "replace")[: 50 * 20]
        chunks = [data[i : i + 50] for i in range(0, max(len(data), 1), 50)]
        if len(chunks) == 1:
            self.send(self.mav.statustext_encode(severity, chunks[0], 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        for i, c in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, c, self._statustext_id, i))

    # ------------------------------------------------------------------ input
    def _parser(self, addr: Address) -> M.MAVLink:
        p = self._parsers.get(addr)
        if p is None:
            p = M.MAVLink(None, srcSystem=self.cfg.sysid, srcComponent=self.cfg.compid)
            p.robust_parsing = True
            if self.cfg.signing_key is not None:
                p.signing.secret_key = self.cfg.signing_key
                p.signing.timestamp = self._signing_now()
                p.signing.allow_unsigned_callback = lambda mav, msg_id: False
            self._parsers[addr] = p
            if len(self._parsers) > MAX_PARSERS:
                self._parsers.popitem(last=False)
        else:
            self._parsers.move_to_end(addr)
        return p

    def handle_datagram(self, data: bytes, addr: Address) -> None:
        """Parse one datagram from ``addr`` and dispatch its messages."""
        self.stats.datagrams += 1
        if not data or data[0] not in (M.PROTOCOL_MARKER_V2, M.PROTOCOL_MARKER_V1):
            # Senders put whole frames in a datagram: one that does not start with a frame is noise.
            self.stats.bad_frames += 1
            return
        p = self._parser(addr)
        try:
            msgs = p.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises for some malformed input even when robust
            msgs = []
            self.stats.bad_frames += 1
            self.rlog("parse", logging.DEBUG, "parse error from %s: %s", addr, exc)
        # A datagram holds whole frames: drop a partial one instead of joining it to the next datagram.
        p.buf = bytearray()
        p.buf_index = 0
        p.expected_length = M.HEADER_LEN_V1 + 2
        p.have_prefix_error = False
        for m in msgs:
            if isinstance(m, M.MAVLink_bad_data):
                if "signature" in str(getattr(m, "reason", "")).lower():
                    self.stats.rejected_signature += 1
                    self.rlog("signature", logging.WARNING, "refused unsigned or badly signed frame from %s", addr)
                else:
                    self.stats.bad_frames += 1
                continue
            self.handle_message(m, addr)

    def handle_message(self, m, addr: Address) -> None:
        """Record and dispatch one decoded message."""
        self.stats.messages += 1
        if self.tlog is not None:
            try:
                self.tlog.write(bytes(m.get_msgbuf()))
            except Exception:
                pass
        if isinstance(m, M.MAVLink_unknown):
            self.stats.unknown_ids += 1
            self._remember(addr)
            return
        if m.get_srcSystem() == self.cfg.sysid and m.get_srcComponent() == self.cfg.compid:
            return  # our own frame coming back
        self._remember(addr)
        ts = getattr(m, "target_system", None)
        if ts is not None and ts not in (0, self.cfg.sysid):
            self.stats.foreign_target += 1
            return
        tc = getattr(m, "target_component", None)
        if tc is not None and tc not in (0, self.cfg.compid):
            self.stats.foreign_target += 1
            return
        h = self.handlers.get(m.get_type())
        if h is None:
            return
        try:
            h(m, addr)
        except Exception:
            self.stats.handler_errors += 1
            self.rlog("handler-" + m.get_type(), logging.ERROR, "handler for %s failed:\n%s",
                      m.get_type(), traceback.format_exc())

    def _remember(self, addr: Address) -> None:
        self.peers[addr] = time.monotonic()
        self.peers.move_to_end(addr)
        while len(self.peers) > MAX_PEERS:
            self.peers.popitem(last=False)

    # ------------------------------------------------------------ zenoh side
    def _poll_remote(self) -> None:
        r = self.remote
        if r is None:
            return
        r.poll()
        changes = r.poll_liveliness()
        for role, up in changes:
            if role == "controller":
                back = up and self.view.controller_seen
                self.view.controller_alive = up
                self.view.controller_seen |= up
                if up:
                    self.statustext(M.MAV_SEVERITY_NOTICE, "controller connected")
                    self.params.invalidate()
                    if back:
                        self.missions.controller_restarted()
                else:
                    self.statustext(M.MAV_SEVERITY_CRITICAL, "controller lost")
            elif role == "sim":
                self.view.sim_alive = up
                self.view.sim_seen |= up
                self.statustext(M.MAV_SEVERITY_NOTICE if up else M.MAV_SEVERITY_CRITICAL,
                                "simulator connected" if up else "simulator lost")
                if not up and self.cfg.on_sim_loss == "exit":
                    log.warning("simulator lost: exiting (--on-sim-loss exit)")
                    self.exit_code = 3
                    self._stop = True
        if changes:  # health changed: say so now, not at the next 1 Hz tick
            self.streams.send_now("HEARTBEAT")
            self.streams.send_now("SYS_STATUS")
        st = r.latest_state()
        if st is not None:
            self.view.set_state(st)
        est = r.latest_estimate()
        if est is not None:
            self.view.set_estimate(est)
        for s in r.statuses():
            old = self.view.status
            self.view.set_status(s)
            if self.cfg.mode_statustext and (old is None or old.mode != s.mode or old.armed != s.armed):
                self.statustext(M.MAV_SEVERITY_INFO,
                                f"mode {modes.name(s.mode)}{' armed' if s.armed else ' disarmed'}")
            self.missions.on_status(old, s)
        for s in r.sim_statuses():
            old = self.view.sim
            self.view.sim = s
            if old is None or old.state != s.state:
                if s.state == SimState.WAITING_CONTROLLER:
                    self.statustext(M.MAV_SEVERITY_WARNING, "simulator waiting for the controller")
                elif s.state == SimState.FINISHED:
                    self.statustext(M.MAV_SEVERITY_NOTICE, "simulation finished")
                elif old is not None:
                    self.statustext(M.MAV_SEVERITY_INFO, "simulator running")
        for ev in r.events():
            text = ev.text if ev.source in ("controller", "link") else f"{ev.source}: {ev.text}"
            self.statustext(int(ev.severity), text)

    # ------------------------------------------------------------------ loop
    def stop(self) -> None:
        self._stop = True

    def step(self, max_wait: float = LOOP_MAX_SLEEP_S) -> None:
        """One loop iteration: wait for input or the next deadline, read, service."""
        now = time.monotonic()
        wait = min(max_wait, max(0.0, self.streams.next_deadline() - now))
        fds = [self.sock] + ([self.remote.wake_fd()] if self.remote is not None else [])
        try:
            ready, _, _ = select.select(fds, [], [], wait)
        except InterruptedError:
            ready = []
        if self.sock in ready:
            for _ in range(MAX_DATAGRAMS_PER_WAKE):
                try:
                    data, addr = self.sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # ICMP errors reported on the socket: ignore
                    continue
                self.handle_datagram(data, addr)
        self.service(time.monotonic())

    def service(self, now: float) -> None:
        """Zenoh input, mission timeouts, telemetry, tlog flush; a failure in one is logged, never fatal."""
        for name, fn in (("zenoh", self._poll_remote), ("missions", lambda: self.missions.tick(now)),
                         ("telemetry", lambda: self.streams.tick(now)),
                         ("tlog", self.tlog.tick if self.tlog is not None else (lambda: None))):
            try:
                fn()
            except Exception:
                self.stats.handler_errors += 1
                self.rlog("service-" + name, logging.ERROR, "%s failed:\n%s", name, traceback.format_exc())
        for addr, seen in list(self.peers.items()):
            if now - seen > PEER_TIMEOUT_S:
                del self.peers[addr]

    def run(self) -> None:
        log.info("MAVLink on udp %s:%d -> %s", *self.local_address,
                 ", ".join(f"{h}:{p}" for h, p in self.targets) or "peers that talk to it")
        while not self._stop:
            self.step()

    def close(self) -> None:
        log.info("stats %s", self.stats)
        self.sock.close()
        if self.tlog is not None:
            self.tlog.close()
        if self.remote is not None:
            self.remote.close()
