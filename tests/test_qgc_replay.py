"""QGroundControl's way with a PX4 vehicle, replayed with pymavlink against the three real processes.

QGroundControl cannot run here; what it sends was read from its source
(``InitialConnectStateMachine.cc``, ``Vehicle.cc``, ``FirmwarePlugin.cc``,
``PX4FirmwarePlugin.cc``, ``GuidedActionsController.qml``) and is done here
message for message: identity 255/190, a GCS HEARTBEAT every second, the
connect order (AUTOPILOT_VERSION, PROTOCOL_VERSION, parameters, mission, fence,
rally downloads), modes changed with the SET_MODE message and validated
against the HEARTBEAT (3 tries of 13 x 100 ms), takeoff as NAV_TAKEOFF with
an AMSL altitude then arm, Start Mission as mission mode then arm, Pause / Go
to / Change altitude as PX4's three DO_REPOSITION forms, Orbit as DO_ORBIT
COMMAND_INT with yaw behaviour 5, Return as AUTO.RTL.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from link_harness import HOME, ground_station, stack
from pymavlink.dialects.v20 import common as M

from link import modes
from link.geodesy import Home
from link.gcs import GroundStation
from link.mission.item import Item

NAN = math.nan
GEO = Home(*HOME)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
PX4 = {"MISSION": (4, 4), "LOITER": (4, 3), "RTL": (4, 5), "LAND": (4, 6), "TAKEOFF": (4, 2), "ORBIT": (3, 1),
       "READY": (4, 1)}


class Qgc:
    """What QGroundControl does for a PX4 vehicle, on a :class:`GroundStation` (the one client)."""

    def __init__(self, gcs: GroundStation) -> None:
        self.g = gcs
        self._hb = 0.0
        self.version = None
        self.protocol = None

    # ---- the background of every QGC session
    def tick(self) -> None:
        if time.monotonic() - self._hb >= 1.0:
            self._hb = time.monotonic()
            self.g.heartbeat()

    def wait(self, what: str, timeout: float, pred) -> object:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.tick()
            m = self.g.recv(0.05)
            if m is not None and pred(m):
                return m
        raise AssertionError(f"QGC: {what} not seen within {timeout:g} s")

    def mode(self) -> tuple[int, int]:
        hb = self.g.seen.heartbeat
        return (hb.custom_mode >> 16 & 255, hb.custom_mode >> 24 & 255)

    def position(self) -> object:
        return self.wait("GLOBAL_POSITION_INT", 3.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT")

    # ---- InitialConnectStateMachine
    def connect(self) -> None:
        self.wait("HEARTBEAT", 30.0, lambda m: m.get_type() == "HEARTBEAT" and m.autopilot == M.MAV_AUTOPILOT_PX4)
        self.version = self.g.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) and \
            self.g.wait("AUTOPILOT_VERSION", 3.0)
        self.protocol = self.g.protocol_version()
        params = self.g.param_list()
        assert params, "no parameters"
        self.params = {p.param_id: p.param_value for p in params}
        for mission_type in self.mission_types():
            assert self.g.download(mission_type=mission_type) is not None

    def max_proto_version(self) -> int:
        """``Vehicle::_setMaxProtoVersionFromBothSources``: PROTOCOL_VERSION's, else 100 (MAVLink 1)."""
        return self.protocol.max_version if self.protocol is not None else 100

    def mission_types(self) -> list[int]:
        """Mission always; fence and rally only when the capability bits say so and MAVLink 2 is on."""
        caps = self.version.capabilities
        out = [M.MAV_MISSION_TYPE_MISSION]
        if caps & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE and self.max_proto_version() >= 200:
            out.append(M.MAV_MISSION_TYPE_FENCE)
        if caps & M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY and self.max_proto_version() >= 200:
            out.append(M.MAV_MISSION_TYPE_RALLY)
        return out

    # ---- FirmwarePlugin::_setFlightModeAndValidate, _armVehicleAndValidate
    def set_flight_mode(self, name: str) -> None:
        main, sub = PX4[name]
        for _attempt in range(3):
            hb = self.g.seen.heartbeat
            base = (hb.base_mode & ~M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            self.g.mav.send(self.g.mavlink.MAVLink_set_mode_message(1, base, modes.pack(main, sub)))
            for _ in range(13):
                self.tick()
                self.g.collect(0.1)
                if self.mode() == (main, sub):
                    return
        raise AssertionError(f"Vehicle not changing to {name} flight mode")

    def arm(self) -> None:
        self.g.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        self.wait("armed", 1.5, lambda m: self.g.seen.armed)

    # ---- GuidedActionsController / PX4FirmwarePlugin
    def takeoff(self, rel: float) -> None:
        amsl = self.position().alt / 1000.0 + max(rel, self.params["MIS_TAKEOFF_ALT"])
        ack = self.g.command_long(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, NAN, NAN, NAN, amsl)
        assert ack.result == M.MAV_RESULT_ACCEPTED, ack
        if not self.g.seen.armed:
            self.arm()

    def start_mission(self) -> None:
        self.set_flight_mode("MISSION")
        if not self.g.seen.armed:
            self.arm()

    def pause(self) -> None:
        ack = self.g.command_long(M.MAV_CMD_DO_REPOSITION, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0,
                                  NAN, NAN, NAN, NAN)
        assert ack.result == M.MAV_RESULT_ACCEPTED, ack

    def goto(self, lat: float, lon: float) -> None:
        amsl = self.position().alt / 1000.0  # QGC keeps the vehicle's altitude
        ack = self.g.command_int(M.MAV_CMD_DO_REPOSITION, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN,
                                 frame=M.MAV_FRAME_GLOBAL, x=round(lat * 1e7), y=round(lon * 1e7), z=amsl)
        assert ack.result == M.MAV_RESULT_ACCEPTED, ack

    def change_altitude(self, change: float) -> None:
        rel = self.position().relative_alt / 1000.0
        new_amsl = HOME[2] + rel + change
        ack = self.g.command_long(M.MAV_CMD_DO_REPOSITION, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0,
                                  NAN, NAN, NAN, new_amsl)
        assert ack.result == M.MAV_RESULT_ACCEPTED, ack

    def orbit(self, lat: float, lon: float, radius: float) -> None:
        amsl = self.position().alt / 1000.0
        ack = self.g.command_int(M.MAV_CMD_DO_ORBIT, radius, NAN, 5, NAN, frame=M.MAV_FRAME_GLOBAL,
                                 x=round(lat * 1e7), y=round(lon * 1e7), z=amsl)
        assert ack.result == M.MAV_RESULT_ACCEPTED, ack


def geo(north: float, east: float, up: float = 0.0) -> tuple[float, float, float]:
    return GEO.to_geodetic(north, east, -up)


def mission() -> list:
    """QGC's plan for PX4: a takeoff and waypoints in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT."""
    pts = [(30.0, 0.0), (30.0, 30.0), (0.0, 30.0)]
    items = [Item(M.MAV_CMD_NAV_TAKEOFF, REL, (0.0, 0.0, 0.0, NAN), *geo(0, 0)[:2], 10.0)]
    items += [Item(M.MAV_CMD_NAV_WAYPOINT, REL, (0.0, 0.0, 0.0, NAN), *geo(n, e)[:2], 10.0) for n, e in pts]
    return [it.to_int(i, mission_type=M.MAV_MISSION_TYPE_MISSION) for i, it in enumerate(items)]


def fence() -> list:
    """An inclusion polygon of 4 vertices, 150 m about home (QGC's geoFence polygon)."""
    corners = [(150.0, -150.0), (150.0, 150.0), (-150.0, 150.0), (-150.0, -150.0)]
    items = [Item(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL, (4.0, 0.0, 0.0, 0.0),
                  *geo(n, e)[:2], 0.0) for n, e in corners]
    return [it.to_int(i, mission_type=M.MAV_MISSION_TYPE_FENCE) for i, it in enumerate(items)]


def rally(north: float, east: float) -> list:
    it = Item(M.MAV_CMD_NAV_RALLY_POINT, REL, (0.0, 0.0, 0.0, 0.0), *geo(north, east)[:2], 15.0)
    return [it.to_int(0, mission_type=M.MAV_MISSION_TYPE_RALLY)]


def ned(pos_msg) -> np.ndarray:
    n, e, d = GEO.to_ned(pos_msg.lat * 1e-7, pos_msg.lon * 1e-7, pos_msg.alt / 1000.0)
    return np.array([n, e, d])


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    with stack(tmp_path_factory.mktemp("qgc")) as s:
        s.gcs = ground_station(s.gcs_port)  # source 255, component 190: QGroundControl's identity
        try:
            yield s
        finally:
            s.gcs.close()


def test_qgroundcontrol_session_from_connect_to_landing(vehicle):
    g = vehicle.gcs
    assert (g.source_system, g.source_component) == (255, 190)
    q = Qgc(g)
    q.connect()
    v = q.version
    assert v.flight_sw_version >> 24 == 1 and v.flight_sw_version >> 16 & 255 >= 14  # no "please upgrade"
    assert q.max_proto_version() == 200  # MAVLink 2, so fence and rally are on
    assert q.mission_types() == [M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY]
    for items, mt in ((mission(), M.MAV_MISSION_TYPE_MISSION), (fence(), M.MAV_MISSION_TYPE_FENCE),
                      (rally(60.0, 45.0), M.MAV_MISSION_TYPE_RALLY)):
        ack = g.upload(items, mission_type=mt)
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED, (mt, ack)

    q.takeoff(10.0)  # disarmed: NAV_TAKEOFF accepted, then QGC arms
    q.wait("10 m up", 60.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 9500)
    q.wait("hold after takeoff", 30.0, lambda m: q.mode() == PX4["LOITER"])

    q.start_mission()
    q.wait("item 2 reached", 60.0, lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 2)

    q.pause()
    q.wait("hold", 5.0, lambda m: q.mode() == PX4["LOITER"])
    q.wait("stopped", 30.0, lambda m: m.get_type() == "LOCAL_POSITION_NED" and math.hypot(m.vx, m.vy) < 0.1)

    lat, lon, _ = geo(-20.0, 10.0)
    q.goto(lat, lon)
    q.wait("there", 60.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT"
           and np.linalg.norm(ned(m)[:2] - [-20.0, 10.0]) < 1.0 and math.hypot(m.vx, m.vy) < 20)

    q.change_altitude(5.0)
    q.wait("15 m up", 60.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT" and abs(m.relative_alt - 15000) < 300)

    lat, lon, _ = geo(-20.0, 25.0)
    q.orbit(lat, lon, 8.0)
    q.wait("orbit mode", 5.0, lambda m: q.mode() == PX4["ORBIT"])
    st = q.wait("orbit status", 5.0, lambda m: m.get_type() == "ORBIT_EXECUTION_STATUS")
    assert st.radius == pytest.approx(8.0) and (st.x, st.y) == (round(lat * 1e7), round(lon * 1e7))
    q.wait("on the circle", 60.0, lambda m: m.get_type() == "GLOBAL_POSITION_INT"
           and abs(np.linalg.norm(ned(m)[:2] - [-20.0, 25.0]) - 8.0) < 1.0)

    q.set_flight_mode("RTL")  # home (32 m away) is closer than the rally point (82 m): home
    q.wait("disarmed after landing", 240.0, lambda m: m.get_type() == "HEARTBEAT" and not q.g.seen.armed)
    p = ned(q.position())
    assert np.linalg.norm(p[:2]) < 1.0  # home: closer than the rally point from the orbit
    assert q.mode() in (PX4["LOITER"], PX4["LAND"])  # PX4 v1.14+: Hold once disarmed on the ground
