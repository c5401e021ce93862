"""The MAVLink adapter: a UDP endpoint that makes the simulated vehicle look like an autopilot.

One thread, one ``select`` loop, non-blocking sockets. Datagrams are parsed
by one pymavlink parser (reset after every datagram, since a UDP datagram
carries whole frames); every well-formed message is recorded to the tlog and
dispatched to the one handler for its type, by the table of
:meth:`Adapter.dispatch_table` (PX4's mavlink receiver is the model: one
``handle_<message>`` per message). The handlers live in the protocol parts
(:mod:`link.handlers`, :mod:`link.streams`), each built here on a
:class:`link.context.LinkContext` and given the few services of the other
parts it needs as explicit callables.

Where frames go (:mod:`link.endpoints`): telemetry to every endpoint (the
fixed ``udpout`` target, the ``--out`` targets, and every peer that talked to
us lately, at most :data:`MAX_PEERS`), each a link with its own sequence
numbers and signing ``link_id``; an answer (whatever a handler sends, now or
from a callback later) only to the endpoint that asked, at most
:data:`link.endpoints.ANSWER_MAX_BYTES` per datagram and within that
address's byte budget. So no datagram from one address makes the adapter send
anything to another.

Signing (``--signing-key``; :mod:`link.signing_state`): one stream table and
one clock for the whole adapter, kept in the state folder; everything sent is
signed, and an unsigned, badly signed, replayed or too old frame is refused
before anything looks at it (:mod:`link.signing_check`: counted, logged
rate-limited): its sender is neither answered nor made a peer.

The adapter's own services, each in its module: STATUSTEXT chunking and rate
limit (:mod:`link.streams.text`), mission uploads (:mod:`link.uploads`), the
other processes' comings and goings (:mod:`link.liveliness`).

Nothing a client sends can crash the loop or make it grow: garbage, bad CRCs,
unknown ids and bad signatures are counted and dropped; an exception in a
handler is logged (rate-limited) and the loop goes on; peers, answer budgets,
signing streams, the tlog and requests in flight are all bounded.
"""

from __future__ import annotations

import logging
import select
import socket
import time
import traceback
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as M

from controller.transport.keys import Keys
from link import modes
from link.config import ConfigError, LinkConfig
from link.context import Address, Handler, LinkContext, RateLimitedLog
from link.endpoints import MAX_PEERS, PEER_TIMEOUT_S, Endpoints, Scope
from link.handlers.commands import Commands
from link.handlers.ftp import Ftp
from link.handlers.logs import Logs
from link.handlers.missions import MissionProtocol
from link.handlers.params import Params
from link.handlers.setpoints import Setpoints
from link.handlers.system import System
from link.liveliness import PeerNotices
from link.signing_check import RefusalLog, SigningParser
from link.signing_state import SigningState, SigningStateError
from link.streams.messages import StreamMessages
from link.streams.scheduler import Streams
from link.streams.text import StatusText
from link.tlog import TlogWriter
from link.uploads import UploadTracker
from link.vehicle import VehicleView

__all__ = ["Adapter", "Stats", "BoundRemote", "MAX_PEERS", "PEER_TIMEOUT_S"]

log = logging.getLogger("link")

MAX_DATAGRAMS_PER_WAKE = 256  # then service timers, so a flood cannot starve telemetry
LOOP_MAX_SLEEP_S = 0.02  # zenoh input is polled at least this often


@dataclass
class Stats:
    """What the adapter counted (logged at exit; SYS_STATUS reports ``bad_frames``)."""

    datagrams: int = 0
    messages: int = 0
    bad_frames: int = 0  # garbage, bad CRC, bad length
    rejected_signature: int = 0  # every frame the signing check refused (the next four, and a full table)
    unsigned: int = 0
    badly_signed: int = 0
    replayed: int = 0  # timestamp not after its stream's last
    too_old: int = 0  # a new stream more than a minute behind the vehicle's clock
    unknown_ids: int = 0
    foreign_target: int = 0  # addressed to another system/component
    handler_errors: int = 0
    sent: int = 0
    send_errors: int = 0
    answers_dropped: int = 0  # over the answer budget of a datagram or of an address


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

        # Signing, the endpoints, the parser. self.mav only builds messages (``ctx.mav.<m>_encode``);
        # each endpoint packs with its own encoder (sequence, link id) and the one signing clock.
        try:
            self.signing = SigningState(cfg.signing_key, cfg.signing_state) if cfg.signing_key is not None else None
        except (SigningStateError, OSError) as exc:
            self.sock.close()
            if self.tlog is not None:
                self.tlog.close()
            raise ConfigError(str(exc)) from exc
        self.endpoints = Endpoints(self.targets, cfg.sysid, cfg.compid, self.signing)
        self.mav = M.MAVLink(None, srcSystem=cfg.sysid, srcComponent=cfg.compid)
        self._parser = SigningParser(self.signing, cfg.sysid, cfg.compid)
        self.refusals = RefusalLog(self.stats, self.rlog, self.signing)
        self._scope: Scope | None = None  # the datagram being answered, while a handler runs
        self.uploads = UploadTracker()  # the mission upload in progress and who sends it
        self.statustext = StatusText(self.mav, self.send, self.rlog)  # chunked, rate-limited

        # The protocol parts, and the services they give one another.
        ctx = LinkContext(cfg=cfg, mav=self.mav, send=self.send, statustext=self.statustext, view=self.view,
                          remote=BoundRemote(remote, self.bind) if remote is not None else None, rlog=self.rlog,
                          send_stream=self._send_stream, bind=self.bind)
        self.setpoints = Setpoints(ctx)
        self.system = System(ctx, on_heartbeat=self.setpoints.heartbeat)
        self.missions = MissionProtocol(ctx)
        self.streams = Streams(ctx, StreamMessages(ctx, mission_current=self.missions.current_for_telemetry,
                                                   link_errors=lambda: self.stats.bad_frames),
                               links=self.endpoints.all, send_to=self.send_to, link_of=self.endpoints.link_for)
        self.commands = Commands(ctx, seq_to_index=self.missions.seq_to_index,
                                 set_interval=lambda mid, us: self.streams.set_interval(mid, us, self._asker()),
                                 get_interval_us=lambda mid: self.streams.get_interval_us(mid, self._asker()))
        self.params = Params(ctx)
        self.ftp = Ftp(ctx)
        self.logs = Logs(ctx, send_to=self._send_to_addr, heard=self._heard)
        self.notices = PeerNotices(self.view, self.statustext, on_controller=self._controller_came,
                                   on_sim_lost=self._sim_lost)
        self.handlers = self.dispatch_table()

    def dispatch_table(self) -> dict[str, Handler]:
        """MAVLink message name -> its handler: every message the vehicle answers, in one place."""
        system, commands, params, missions = self.system, self.commands, self.params, self.missions
        setpoints = self.setpoints
        return {
            "HEARTBEAT": system.handle_heartbeat,
            "SET_MODE": commands.handle_set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": setpoints.handle_set_position_target_local_ned,
            "SET_POSITION_TARGET_GLOBAL_INT": setpoints.handle_set_position_target_global_int,
            "SET_ATTITUDE_TARGET": setpoints.handle_set_attitude_target,
            "MANUAL_CONTROL": setpoints.handle_manual_control,
            "FOLLOW_TARGET": setpoints.handle_follow_target,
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
            "LOG_REQUEST_LIST": self.logs.handle_log_request_list,
            "LOG_REQUEST_DATA": self.logs.handle_log_request_data,
            "LOG_REQUEST_END": self.logs.handle_log_request_end,
            "LOG_ERASE": self.logs.handle_log_erase,
        }

    # -------------------------------------------------------------- plumbing
    @staticmethod
    def _resolve(host: str, port: int) -> tuple[str, int]:
        try:
            return socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4][:2]
        except OSError as exc:
            raise ConfigError(f"cannot resolve {host}:{port}: {exc}") from exc

    @property
    def peers(self):
        """The remembered peers: address -> :class:`link.endpoints.Link`."""
        return self.endpoints.peers

    def _asker(self):
        """The endpoint of the ground station being answered now, or None."""
        return self.endpoints.link_for(self._scope.addr) if self._scope is not None else None

    def bind(self, fn):
        """``fn``, to run later as an answer to the datagram being handled now (see LinkContext.bind)."""
        scope = self._scope
        if scope is None:
            return fn

        def bound(*args, **kw):
            prev, self._scope = self._scope, scope
            try:
                return fn(*args, **kw)
            finally:
                self._scope = prev

        return bound

    def send(self, msg) -> None:
        """Send ``msg`` (pymavlink message): the answer to the asker while answering, else to every endpoint."""
        scope = self._scope
        if scope is None:
            self.send_to(msg, self.endpoints.all())
            return
        link = self.endpoints.link_for(scope.addr)
        if link is None:  # the asker was forgotten meanwhile (a full peer table)
            self.stats.answers_dropped += 1
            return
        self.send_to(msg, [link], scope)

    def send_to(self, msg, links: list, scope: Scope | None = None) -> None:
        """Pack ``msg`` for each of ``links`` (signed when a key is set), record one copy, send it.

        With ``scope``, each frame must fit the answer budget (else it is dropped and counted).
        """
        recorded = False
        for link in links:
            try:
                frame = self.endpoints.pack(link, msg)
            except Exception as exc:  # a field out of range for its type: a bug, not a crash
                self.stats.handler_errors += 1
                self.rlog("pack-" + msg.get_type(), logging.ERROR, "cannot pack %s: %s", msg.get_type(), exc)
                return
            if scope is not None and not self.endpoints.admit(scope, len(frame)):
                self.stats.answers_dropped += 1
                self.rlog("answer-budget", logging.WARNING, "answer to %s:%d over its budget: %s dropped",
                          *scope.addr, msg.get_type())
                continue
            if not recorded and self.tlog is not None:
                self.tlog.write(frame)
                recorded = True
            try:
                self.sock.sendto(frame, link.addr)
                self.stats.sent += 1
            except OSError as exc:  # refused, unreachable, buffer full: drop, never block
                self.stats.send_errors += 1
                self.rlog("send", logging.DEBUG, "sendto %s: %s", link.addr, exc)
            self.endpoints.sent(link)

    def _send_to_addr(self, msg, addr: Address) -> None:
        """``msg`` to the endpoint at ``addr`` alone, outside the answer budget (a log download's LOG_DATA)."""
        link = self.endpoints.link_for(addr)
        if link is not None:
            self.send_to(msg, [link])

    def _heard(self, addr: Address) -> float:
        link = self.endpoints.link_for(addr)
        return link.heard if link is not None else float("-inf")

    def _send_stream(self, name: str) -> bool:
        return self.streams.send_now(name)

    # ------------------------------------------------------------------ input
    def handle_datagram(self, data: bytes, addr: Address) -> None:
        """Parse one datagram from ``addr`` and dispatch its messages (answers go back to ``addr`` only)."""
        self.stats.datagrams += 1
        if not data or data[0] not in (M.PROTOCOL_MARKER_V2, M.PROTOCOL_MARKER_V1):
            # Senders put whole frames in a datagram: one that does not start with a frame is noise.
            self.stats.bad_frames += 1
            return
        p = self._parser
        p.refusals.clear()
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
        refusals, p.refusals = p.refusals, []
        scope = Scope(addr)
        for m in msgs:
            if isinstance(m, M.MAVLink_bad_data):
                if "signature" not in str(getattr(m, "reason", "")).lower():  # (those are in refusals)
                    self.stats.bad_frames += 1
                continue
            self.handle_message(m, addr, scope)
        for r in refusals:
            self.refusals.refused(r, addr)

    def handle_message(self, m, addr: Address, scope: Scope | None = None) -> None:
        """Record and dispatch one decoded (and, with signing, verified) message from ``addr``."""
        if isinstance(m, M.MAVLink_unknown):
            if self.signing is not None and not self.refusals.signed_unknown(m, addr):
                return
            self.stats.messages += 1
            self.stats.unknown_ids += 1
            self._record(m)
            self.endpoints.remember(addr, time.monotonic())
            return
        self.stats.messages += 1
        self._record(m)
        if m.get_srcSystem() == self.cfg.sysid and m.get_srcComponent() == self.cfg.compid:
            return  # our own frame coming back
        self.endpoints.remember(addr, time.monotonic())
        ts = getattr(m, "target_system", None)
        if ts is not None and ts not in (0, self.cfg.sysid):
            self.stats.foreign_target += 1
            return
        tc = getattr(m, "target_component", None)
        if tc is not None and tc not in (0, self.cfg.compid):
            self.stats.foreign_target += 1
            return
        name = m.get_type()
        h = self.handlers.get(name)
        if h is None:
            return
        prev, self._scope = self._scope, scope if scope is not None else Scope(addr)
        try:
            h(m, addr)
        except Exception:
            self.stats.handler_errors += 1
            self.rlog("handler-" + name, logging.ERROR, "handler for %s failed:\n%s", name, traceback.format_exc())
        finally:
            self._scope = prev
        self.uploads.heard(name, addr, self.missions.upload)

    def _record(self, m) -> None:
        if self.tlog is not None:
            try:
                self.tlog.write(bytes(m.get_msgbuf()))
            except Exception:
                pass

    # ------------------------------------------------------------ zenoh side
    def _controller_came(self, back: bool) -> None:
        self.params.invalidate()  # its table may differ: fetched again when asked
        if back:
            self.missions.controller_restarted()

    def _sim_lost(self) -> None:
        if self.cfg.on_sim_loss == "exit":
            log.warning("simulator lost: exiting (--on-sim-loss exit)")
            self.exit_code = 3
            self._stop = True

    def _poll_remote(self) -> None:
        r = self.remote
        if r is None:
            return
        r.poll()
        changes = r.poll_liveliness()
        self.notices.liveliness(changes)
        if changes:  # health changed: say so now, not at the next 1 Hz tick
            self.streams.send_now("HEARTBEAT")
            self.streams.send_now("SYS_STATUS")
        bat = r.battery()
        if bat is not None:
            self.view.battery = bat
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
            self.notices.sim_status(s)
        for ev in r.events():
            text = ev.text if ev.source in ("controller", "link") else f"{ev.source}: {ev.text}"
            self.statustext(int(ev.severity), text)

    # ------------------------------------------------------------------ loop
    def stop(self) -> None:
        self._stop = True

    def step(self, max_wait: float = LOOP_MAX_SLEEP_S) -> None:
        """One loop iteration: wait for input or the next deadline, read, service."""
        now = time.monotonic()
        wait = min(max_wait, max(0.0, min(self.streams.next_deadline(), self.logs.next_deadline()) - now))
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

    def _mission_tick(self, now: float) -> None:
        """The mission protocol's timers; a retry answers the address the upload comes from."""
        prev, self._scope = self._scope, self.uploads.scope(self.missions.upload)
        try:
            self.missions.tick(now)
        finally:
            self._scope = prev

    def _flush_signing(self, now: float) -> None:
        if self.signing is not None:
            self.signing.flush(now)

    def service(self, now: float) -> None:
        """Zenoh input, mission timeouts, telemetry, tlog and signing state; a failure is logged, never fatal."""
        for name, fn in (("zenoh", self._poll_remote), ("missions", lambda: self._mission_tick(now)),
                         ("telemetry", lambda: self.streams.tick(now)), ("logs", lambda: self.logs.tick(now)),
                         ("tlog", self.tlog.tick if self.tlog is not None else (lambda: None)),
                         ("signing state", lambda: self._flush_signing(now))):
            try:
                fn()
            except Exception:
                self.stats.handler_errors += 1
                self.rlog("service-" + name, logging.ERROR, "%s failed:\n%s", name, traceback.format_exc())
        self.endpoints.expire(now)

    def run(self) -> None:
        log.info("MAVLink on udp %s:%d -> %s", *self.local_address,
                 ", ".join(f"{h}:{p}" for h, p in self.targets) or "peers that talk to it")
        sg = self.signing
        if sg is not None and sg.restored:
            log.info("signing: %d streams and the clock restored from %s", sg.restored_streams, sg.path)
        elif sg is not None:
            log.info("signing: a new state file, %s", sg.path)
        while not self._stop:
            self.step()

    def close(self) -> None:
        log.info("stats %s", self.stats)
        if self.signing is not None:
            try:
                self.signing.flush(force=True)
            except SigningStateError as exc:
                log.error("%s", exc)
        self.sock.close()
        if self.tlog is not None:
            self.tlog.close()
        if self.remote is not None:
            self.remote.close()


class BoundRemote:
    """The zenoh side as the protocol parts see it (:class:`link.context.RemoteRequests`), answers bound."""

    def __init__(self, remote, bind) -> None:
        self._remote, self._bind = remote, bind

    def request(self, payload: bytes, on_done, *, sim: bool = False) -> None:
        """Ask the controller (``sim``: the simulator); ``on_done(reply | None, error)`` answers the asker."""
        self._remote.request(payload, self._bind(on_done), sim=sim)

    def publish_setpoint(self, payload: bytes) -> None:
        """A stream sample for the controller (offboard setpoints, sticks, ground-station heartbeats)."""
        self._remote.publish_setpoint(payload)
