"""controller.flightlog.logger: PX4's logger in one process, the autopilot flying the real plant.

The logger is driven as the controller node drives it (a step after each
control step, the autopilot's events and parameter changes, battery samples
on their own); what it wrote is read back by pyulog, as PX4's tools read it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from autopilot_sim import Sim

import pyulog
from pyulog.px4 import PX4ULog
from controller.flightlog.logger import BATTERY_LAG_US, FlightLogger, LogError, LoggerConfig, log_name, utc_from_text
from controller.flightlog.px4 import NAV_STATE, SdlogMode
from controller.flightlog.topics import BY_NAME, PROJECT_TOPICS, TOPICS
from controller.model.enums import Command, Mode
from controller.transport import wire

UTC0 = utc_from_text("2025-01-01T12:00:00Z")


class Rig:
    """The autopilot on the plant (tests/autopilot_sim.py) with a flight logger beside it, as the node runs it."""

    def __init__(self, tmp_path, *, sdlog: float | None = None, flight: bool = True, log_dir: bool = True,
                 estimator=None, **cfg):
        self.sim = Sim()
        self.ap = self.sim.ap
        if sdlog is not None:
            assert self.ap.handle_param(wire.ParamRequest(wire.ParamOp.SET, "SDLOG_MODE", sdlog)).result == 0
        self.config = LoggerConfig(flight_path=tmp_path / "flight.ulg" if flight else None,
                                   log_dir=tmp_path / "log" if log_dir else None, utc_start_us=UTC0, law="wang_su",
                                   **cfg)
        self.log = FlightLogger(self.config, self.ap, estimator or _Truth(), self.config.home_position(),
                                self.ap.nominal, "repaired")
        self.battery_at = 0.0

    def run(self, seconds: float) -> None:
        sim, ap, lg = self.sim, self.ap, self.log
        for _ in range(int(round(seconds / 0.002))):
            p = sim.plant
            x = p.x.copy()
            x.flags.writeable = False  # as the node's: a view of its payload
            T, tq = ap.step(sim.seq, p.t, x, p.on_ground)
            lg.step(p.t, x, x, None, p.on_ground)
            for ev in ap.drain_events():
                lg.event(int(ev.severity), ev.text)
            if p.t >= self.battery_at:
                lg.battery(p.t, 16.0 - p.t * 0.01, 12.0, 0.9, p.t * 3.0, 4.0)
                self.battery_at = p.t + 0.1
            sim.seq += 1
            p.step(T, tq, 2)

    def cmd(self, command, **kw):
        return self.ap.handle_command(wire.CommandRequest(command, **kw))

    def param(self, name: str, value: float) -> None:
        rep = self.ap.handle_param(wire.ParamRequest(wire.ParamOp.SET, name, value))
        assert rep.result == 0
        for n, v in rep.params:
            self.log.param_changed(n, v)

    def flight(self, hold: float = 1.0) -> None:
        """Arm, take off to 2 m, hold, land and disarm (COM_DISARM_LAND)."""
        self.run(0.2)
        assert self.cmd(Command.ARM).result == 0
        self.run(0.2)
        assert self.cmd(Command.TAKEOFF, p1=2.0).result == 0
        self.run(3.0 + hold)
        assert self.cmd(Command.LAND).result == 0
        self.run(8.0)
        assert self.ap.mode == Mode.DISARMED


class _Truth:
    """The truth estimator (what a node without --estimator ekf flies on)."""

    def update(self, t, x, meas=None):
        return x


class _Reporting(_Truth):
    """The truth with a health and a summary that give each field its own value (exact in float32)."""

    def __init__(self):
        from controller.estimation.health import TRUTH

        self.h = dataclasses.replace(
            TRUTH, t=0.0, xy_valid=False, v_xy_valid=False, eph=1.5, epv=2.5, evh=0.75, evv=0.375,
            vel_test_ratio=0.5, pos_test_ratio=1.25, hgt_test_ratio=0.25, baro_test_ratio=0.25, mag_test_ratio=0.125,
            cs_gnss_pos=False, cs_gps_hgt=False, cs_inertial_dead_reckoning=True, fs_bad_acc_vertical=True,
            reject_hor_pos=True, xy_reset_counter=3, z_reset_counter=4, vxy_reset_counter=5, vz_reset_counter=6,
            delta_xy=(0.5, -0.25), delta_z=0.75, delta_vxy=(-1.5, 2.0), delta_vz=0.625)

    def health(self):
        return self.h

    def summary(self):
        return {"vel_ratio": 0.5, "pos_horiz_ratio": 1.25, "pos_vert_ratio": 0.375, "hgt_ratio": 0.25,
                "mag_ratio": 0.125, "since_mag": 0.1}


def _ulog(path):
    u = pyulog.ULog(str(path))
    assert not u.file_corruption
    return u


def _status(u):
    d = u.get_dataset("vehicle_status").data
    return d["timestamp"], d["arming_state"], d["nav_state"]


def test_a_file_per_armed_flight_named_by_its_utc_start_closed_at_the_disarm(tmp_path):
    r = Rig(tmp_path)
    r.flight()
    r.flight()
    entries = r.log.entries()
    assert [(e.name, e.utc_s) for e in entries] == [  # oldest first: the listing's ids
        ("2025-01-01/12_00_00.ulg", UTC0 // 10**6), ("flight.ulg", UTC0 // 10**6),
        ("2025-01-01/12_00_12.ulg", UTC0 // 10**6 + 12)]
    assert log_name(UTC0 + 12_600_000) == "2025-01-01/12_00_12.ulg"
    assert r.log.files == [tmp_path / "flight.ulg"]  # both flights' logs are closed, the whole run's goes on
    for e, (armed_at, disarmed_at) in zip((entries[0], entries[2]), ((200_000, 11_500_000), (12_600_000, 23_900_000))):
        u = _ulog(tmp_path / "log" / e.name)
        t, arming, _ = _status(u)
        assert (u.start_timestamp, t[0], arming[0]) == (armed_at, armed_at, 2)  # from the arming step
        assert (t[-1], arming[-1], u.last_timestamp) == (disarmed_at, 1, disarmed_at)  # to the disarming step
        assert e.size == (tmp_path / "log" / e.name).stat().st_size
    r.log.close()
    whole = _ulog(tmp_path / "flight.ulg")
    t, arming, nav = _status(whole)
    edges = np.flatnonzero(np.diff(arming) != 0) + 1
    assert (whole.start_timestamp, t[0]) == (0, 0) and list(t[edges]) == [200_000, 11_500_000, 12_600_000, 23_900_000]


def test_two_logs_starting_in_one_second_get_their_own_names(tmp_path):
    r = Rig(tmp_path, flight=False)
    r.run(0.1)
    for _ in range(2):
        assert r.cmd(Command.ARM).result == 0
        r.run(0.1)
        assert r.cmd(Command.DISARM).result == 0
        r.run(0.1)
    assert [e.name for e in r.log.entries()] == ["2025-01-01/12_00_00.ulg", "2025-01-01/12_00_00_1.ulg"]


@pytest.mark.parametrize("mode, starts, ends", [
    (SdlogMode.DISABLED, [], []),
    (SdlogMode.BOOT_UNTIL_DISARM, [0, 12_600_000], [11_500_000, 23_900_000]),  # then a log per armed flight
    (SdlogMode.BOOT_UNTIL_SHUTDOWN, [0], [24_798_000]),  # the last step
    (SdlogMode.AUX1, [200_000, 12_600_000], [11_500_000, 23_900_000]),  # no RC switch here: as while armed
    (SdlogMode.FIRST_ARM_UNTIL_SHUTDOWN, [200_000], [24_798_000])])
def test_sdlog_mode_says_when_logs_start_and_stop(tmp_path, mode, starts, ends):
    r = Rig(tmp_path, sdlog=mode, flight=False)
    r.flight()
    r.flight()
    r.log.close()
    logs = [_ulog(tmp_path / "log" / e.name) for e in r.log.entries()]
    assert [u.start_timestamp for u in logs] == starts
    assert [u.last_timestamp for u in logs] == ends


def test_every_topic_and_field_is_logged_with_times_that_only_go_forward(tmp_path):
    r = Rig(tmp_path, log_dir=False)
    r.flight()
    r.log.close()
    u = _ulog(tmp_path / "flight.ulg")
    PX4ULog(u).add_roll_pitch_yaw()  # what Flight Review does first
    sensorless = {"vehicle_gps_position", "sensor_combined", "vehicle_air_data", "vehicle_magnetometer",
                  "estimator_status", "estimator_innovation_test_ratios"}  # no sensors, no EKF here
    for topic in TOPICS + PROJECT_TOPICS:
        if topic.name in sensorless:
            continue
        d = u.get_dataset(topic.name).data
        for f in topic.fields:
            names = [f.name] if not f.count or f.type == "char" else [f"{f.name}[{i}]" for i in range(f.count)]
            assert all(n in d for n in names), (topic.name, f.name)
        assert np.all(np.diff(d["timestamp"].astype(np.int64)) > 0), topic.name
    q = u.get_dataset("vehicle_attitude_groundtruth").data
    assert np.allclose(q["q[0]"] ** 2 + q["q[1]"] ** 2 + q["q[2]"] ** 2 + q["q[3]"] ** 2, 1.0, atol=1e-6)


def test_the_default_rates_are_pxs_intervals_and_full_rate_is_every_step(tmp_path):
    r = Rig(tmp_path, log_dir=False)
    r.run(2.0)
    r.log.close()
    u = _ulog(tmp_path / "flight.ulg")
    for name in ("vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity_groundtruth",
                 "vehicle_local_position_groundtruth"):
        dt = np.diff(u.get_dataset(name).data["timestamp"].astype(np.int64))
        assert set(dt.tolist()) == {BY_NAME[name].interval_ms * 1000}, name
    (tmp_path / "full").mkdir()
    r = Rig(tmp_path / "full", log_dir=False, full_rate=True)
    r.run(2.0)
    r.log.close()
    u = _ulog(tmp_path / "full" / "flight.ulg")
    for name in ("vehicle_local_position", "vehicle_attitude", "actuator_motors", "vehicle_global_position"):
        assert set(np.diff(u.get_dataset(name).data["timestamp"].astype(np.int64)).tolist()) == {2000}, name


def test_every_mode_is_logged_as_a_px4_navigation_state():
    """A mode without one would stop the flight log the first time it is flown (a KeyError in the step)."""
    assert set(NAV_STATE) == set(Mode)
    assert (NAV_STATE[Mode.FOLLOW], NAV_STATE[Mode.DESCEND]) == (19, 12)  # AUTO_FOLLOW_TARGET, DESCEND


def test_status_modes_are_pxs_navigation_states_and_the_strings_and_changes_are_at_their_step(tmp_path):
    r = Rig(tmp_path, log_dir=False)
    r.run(0.5)
    r.param("MPC_THR_HOVER", 0.4)
    r.flight(hold=0.5)
    r.log.close()
    u = _ulog(tmp_path / "flight.ulg")
    t, arming, nav = _status(u)
    changes = [int(nav[i]) for i in np.r_[0, np.flatnonzero(np.diff(nav) != 0) + 1]]
    assert changes == [NAV_STATE[m] for m in (Mode.DISARMED, Mode.TAKEOFF, Mode.HOLD, Mode.LAND, Mode.ARMED)]
    assert (NAV_STATE[Mode.TAKEOFF], NAV_STATE[Mode.LAND], NAV_STATE[Mode.HOLD]) == (17, 18, 4)  # PX4's numbers
    texts = {m.message: m.timestamp for m in u.logged_messages}
    assert "armed" in texts and "takeoff complete" in texts and "touchdown" in texts
    i = np.flatnonzero(nav == NAV_STATE[Mode.TAKEOFF])[0]
    assert texts["mode TAKEOFF"] <= t[i] <= texts["mode TAKEOFF"] + 2000  # said when asked, logged at the next step
    assert [(n, round(v, 6)) for _, n, v in u.changed_parameters] == [("MPC_THR_HOVER", 0.4)]
    law = u.get_dataset("vtol_control_law").data
    assert law["variant"][0] == 1 and law["mpc_thr_hover"][-1] == pytest.approx(0.4)
    assert u.initial_parameters["SYS_AUTOSTART"] == 4001 and u.initial_parameters["MAV_TYPE"] == 2
    assert u.msg_info_dict["ver_sw_release"] == 0x010F04FF and u.msg_info_dict["sys_name"] == "PX4"


def test_follow_me_is_logged_as_pxs_auto_follow_target_and_the_log_goes_on(tmp_path):
    r = Rig(tmp_path, log_dir=False)
    r.run(0.2)
    assert r.cmd(Command.ARM).result == 0
    assert r.cmd(Command.TAKEOFF, p1=3.0).result == 0
    r.run(5.0)
    assert r.cmd(Command.SET_MODE, p1=float(Mode.FOLLOW)).result == 0
    for _ in range(20):  # a target streamed at 10 Hz
        r.ap.handle_setpoint(wire.FollowTargetMsg((10.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        r.run(0.1)
    assert r.ap.mode == Mode.FOLLOW and r.log.files  # still logging
    t_end = r.sim.plant.t
    r.log.close()
    t, arming, nav = _status(u := _ulog(tmp_path / "flight.ulg"))
    assert nav[-1] == 19 and np.flatnonzero(nav == 19)[0] > 0
    assert t[-1] / 1e6 == pytest.approx(t_end, abs=0.003)  # to the last step
    assert u.get_dataset("vehicle_local_position").data["timestamp"][-1] / 1e6 > t_end - 0.11


def test_a_failsafe_is_logged_as_px4_logs_it_and_the_summary_tells_it(tmp_path):
    from controller.flightlog.reader import read_ulog
    from sitl.logs import log_figures

    r = Rig(tmp_path, log_dir=False)
    r.param("GF_MAX_VER_DIST", 1.0)  # below the takeoff's 2 m: the geofence's action (GF_ACTION 2, hold)
    r.flight(hold=2.0)
    r.log.close()
    u = _ulog(tmp_path / "flight.ulg")
    d = u.get_dataset("vehicle_status").data
    fs = d["failsafe"].astype(bool)
    assert fs.any() and not fs[0] and not fs[-1]  # set by the breach, cleared by the pilot's LAND
    first = np.flatnonzero(fs)[0]
    assert d["nav_state"][first] == NAV_STATE[Mode.HOLD]
    fig = log_figures(read_ulog(tmp_path / "flight.ulg"))
    assert len(fig.failsafes) == 1
    t, mode, said = fig.failsafes[0]
    assert t == pytest.approx(d["timestamp"][first] / 1e6) and mode == "AUTO_LOITER" and "geofence" in said


def test_a_battery_sample_lands_at_its_own_time_whenever_it_arrives(tmp_path):
    def run(folder, late: bool):
        folder.mkdir()
        r = Rig(folder, log_dir=False)
        r.battery_at = math.inf  # fed here instead
        for k in range(40):
            t = k * 0.1
            if late:  # on its own key it may come a few steps after its time, inside the lag
                r.run(0.01)
                r.log.battery(t, 16.0, 12.0, 0.9, t, 4.0)
                r.run(0.09)
            else:
                r.log.battery(t, 16.0, 12.0, 0.9, t, 4.0)
                r.run(0.1)
        r.log.close()
        return (folder / "flight.ulg").read_bytes()

    assert BATTERY_LAG_US >= 2000  # more than one control period
    assert run(tmp_path / "early", False) == run(tmp_path / "late", True)
    u = _ulog(tmp_path / "early" / "flight.ulg")
    bt = u.get_dataset("battery_status").data["timestamp"]
    assert set(np.diff(bt.astype(np.int64)).tolist()) == {200_000}  # PX4's 5 Hz from 10 Hz samples


def test_listing_reading_and_erasing_serve_only_the_logs_there_are(tmp_path):
    r = Rig(tmp_path)
    r.flight()
    r.run(0.5)
    assert r.cmd(Command.ARM).result == 0
    r.run(0.5)  # a second flight's log is open
    entries = r.log.entries()
    names = [e.name for e in entries]
    assert names == ["2025-01-01/12_00_00.ulg", "flight.ulg", "2025-01-01/12_00_12.ulg"]
    whole = (tmp_path / "log" / names[0]).read_bytes()
    assert entries[0].size == len(whole) and entries[0].utc_s == (UTC0 + 200_000) // 1_000_000
    assert r.log.read(names[0], 0, 1000) == whole[:1000]
    assert r.log.read(names[0], len(whole) - 10, 1000) == whole[-10:]
    assert r.log.read(names[0], len(whole) + 5, 90) == b""
    for bad in ("../flight.ulg", "/etc/passwd", "2025-01-01/nope.ulg", ""):
        with pytest.raises(LogError):
            r.log.read(bad, 0, 10)
    with pytest.raises(LogError):
        r.log.read(names[0], 0, 1 << 20)
    assert r.log.erase() == 1  # the closed one; the open one and the whole run's stay
    assert [e.name for e in r.log.entries()] == names[1:]


def test_a_failing_pilot_stops_the_log_not_the_flight(tmp_path, caplog):
    r = Rig(tmp_path, log_dir=False)
    r.run(0.5)

    def broken():
        raise RuntimeError("no setpoint")

    r.ap.log_setpoint = broken
    assert r.cmd(Command.ARM).result == 0
    assert r.cmd(Command.TAKEOFF, p1=2.0).result == 0
    r.run(1.0)  # the steps go on
    assert r.sim.plant.x[2] < -0.1 and "the flight log stopped" in caplog.text
    assert r.log.files == []
    u = _ulog(tmp_path / "flight.ulg")  # what was written is whole
    assert u.last_timestamp >= 400_000


def test_utc_start_reads_iso_times_and_refuses_the_rest():
    assert utc_from_text("2025-01-01T12:00:00Z") == 1735732800 * 10**6
    assert utc_from_text("2025-01-01T13:00:00+01:00") == 1735732800 * 10**6
    with pytest.raises(ValueError, match="ISO 8601"):
        utc_from_text("yesterday")


def test_the_bare_track_pilot_is_logged_as_pxs_first_external_mode(tmp_path):
    from controller.autopilot.pilot import TrackPilot
    from controller.scenario import load_scenario, make_controller, make_trajectory
    from sitl.physics.plant import Plant

    sc = load_scenario("paper")
    pilot = TrackPilot(make_controller(sc, "wang_su_repaired", 0), make_trajectory(sc))
    plant = Plant.from_scenario(sc)
    cfg = LoggerConfig(flight_path=tmp_path / "flight.ulg", utc_start_us=UTC0)
    lg = FlightLogger(cfg, pilot, _Truth(), cfg.home_position(), pilot.controller.nominal, "repaired")
    pilot.reset(plant.t, plant.x)
    for seq in range(500):
        x = plant.x.copy()
        x.flags.writeable = False
        T, tq = pilot.step(seq, plant.t, x, plant.on_ground)
        lg.step(plant.t, x, x, None, plant.on_ground)
        plant.step(T, tq, 2)
    lg.close()
    u = _ulog(tmp_path / "flight.ulg")
    t, arming, nav = _status(u)
    assert set(nav.tolist()) == {NAV_STATE[Mode.TRACK]} == {23} and set(arming.tolist()) == {2}
    sp = u.get_dataset("vehicle_local_position_setpoint").data
    assert len(sp["timestamp"]) == 10 and np.all(np.isfinite(sp["x"]))
    assert u.initial_parameters == {}  # the bare pilot has none


def test_the_ekfs_descend_and_its_health_are_logged_as_ekf2_and_the_commander_log_them(tmp_path):
    """GPS stuck in a hold: the estimate's validity, accuracy and flags at each logged step are the EKF's
    health then (vehicle_local_position, estimator_status), and the failsafe's DESCEND is PX4's nav state 12."""
    from ekf_sim import EkfSim
    from sitl.sensors import failures as F

    sim = EkfSim(seed=1)
    cfg = LoggerConfig(flight_path=tmp_path / "flight.ulg", utc_start_us=UTC0, law="wang_su", estimator="ekf")
    lg = FlightLogger(cfg, sim.ap, sim.ekf, cfg.home_position(), sim.ap.nominal, "repaired")
    health = {}

    def log_step(t, x, xe, meas, on_ground):
        lg.step(t, x, xe, meas, on_ground)
        health[int(t * 1e6 + 0.5)] = sim.ekf.health()

    sim.observers.append(log_step)
    sim.hovering(10.0)
    sim.inject(F.GPS, F.STUCK)
    assert sim.run(8.0, until=lambda s: s.ap.mode == Mode.DESCEND)
    sim.run(1.0)
    lg.close()
    u = _ulog(tmp_path / "flight.ulg")
    t, arming, nav = _status(u)
    st = u.get_dataset("vehicle_status").data
    i = np.flatnonzero(nav == 12)[0]
    assert st["failsafe"][i] and nav[i - 1] == NAV_STATE[Mode.HOLD] and nav[-1] == 12

    f32 = np.float32
    lp = u.get_dataset("vehicle_local_position").data
    for k, ts in enumerate(lp["timestamp"]):
        h = health[int(ts)]
        assert (lp["xy_valid"][k], lp["z_valid"][k], lp["v_xy_valid"][k], lp["v_z_valid"][k]) == (
            h.xy_valid, h.z_valid, h.v_xy_valid, h.v_z_valid), ts
        assert (lp["eph"][k], lp["epv"][k], lp["evh"][k], lp["evv"][k]) == (f32(h.eph), f32(h.epv), f32(h.evh),
                                                                            f32(h.evv)), ts
        assert lp["dead_reckoning"][k] == h.cs_inertial_dead_reckoning and lp["xy_reset_counter"][k] == \
            h.xy_reset_counter
    assert not lp["xy_valid"][-1] and lp["z_valid"][-1] and lp["dead_reckoning"][-1]  # it descends on the height
    es = u.get_dataset("estimator_status").data
    for k, ts in enumerate(es["timestamp"]):
        h = health[int(ts)]
        assert es["pos_horiz_accuracy"][k] == f32(h.eph) and es["pos_vert_accuracy"][k] == f32(h.epv), ts
        for field, want in (("vel_test_ratio", h.vel_test_ratio), ("pos_test_ratio", h.pos_test_ratio),
                            ("hgt_test_ratio", h.hgt_test_ratio), ("hdg_test_ratio", h.mag_test_ratio)):
            assert es[field][k] == f32(want) or np.isnan(es[field][k]) and math.isnan(want), (ts, field)
        flags = int(es["control_mode_flags"][k])
        assert bool(flags & 4) == h.cs_gnss_pos and bool(flags & 1 << 44) == h.cs_gnss_vel
        assert bool(flags & 512) == h.cs_baro_hgt and bool(flags & 1 << 29) == h.cs_inertial_dead_reckoning
        assert bool(int(es["solution_status_flags"][k]) & 8) == h.xy_valid
    assert int(es["control_mode_flags"][-1]) & 1 << 29 and not int(es["control_mode_flags"][0]) & 1 << 29


def test_each_health_field_lands_in_the_px4_field_of_its_name(tmp_path):
    r = Rig(tmp_path, log_dir=False, estimator=_Reporting())
    r.run(0.6)
    r.log.close()
    u = _ulog(tmp_path / "flight.ulg")
    lp = {k: v[-1] for k, v in u.get_dataset("vehicle_local_position").data.items()}
    assert [lp[k] for k in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "dead_reckoning")] == [0, 1, 0, 1, 1]
    assert [lp[k] for k in ("eph", "epv", "evh", "evv")] == [1.5, 2.5, 0.75, 0.375]
    assert [lp[k] for k in ("xy_reset_counter", "z_reset_counter", "vxy_reset_counter", "vz_reset_counter")] == \
        [3, 4, 5, 6]
    assert [lp[k] for k in ("delta_xy[0]", "delta_xy[1]", "delta_z", "delta_vxy[0]", "delta_vxy[1]", "delta_vz")] == \
        [0.5, -0.25, 0.75, -1.5, 2.0, 0.625]
    gp = {k: v[-1] for k, v in u.get_dataset("vehicle_global_position").data.items()}
    assert [gp[k] for k in ("eph", "epv", "lat_lon_reset_counter", "alt_reset_counter", "delta_alt",
                            "dead_reckoning")] == [1.5, 2.5, 3, 4, -0.75, 1]
    truth = {k: v[-1] for k, v in u.get_dataset("vehicle_local_position_groundtruth").data.items()}
    assert truth["xy_valid"] == 1 and truth["eph"] == 0.0 and truth["xy_reset_counter"] == 0
    es = {k: v[-1] for k, v in u.get_dataset("estimator_status").data.items()}
    assert [es[k] for k in ("pos_horiz_accuracy", "pos_vert_accuracy", "vel_test_ratio", "pos_test_ratio",
                            "hgt_test_ratio", "hdg_test_ratio")] == [1.5, 2.5, 0.5, 1.25, 0.25, 0.125]
    # tilt, yaw aligned; 3-axis mag; baro height; inertial dead reckoning; GNSS velocity (not in air: disarmed)
    assert es["control_mode_flags"] == 1 | 2 | 32 | 512 | 1 << 29 | 1 << 44
    assert es["filter_fault_flags"] == 1 << 16
    assert es["solution_status_flags"] == 1 | 4 | 32 | 1024 | 2048  # attitude, v_z, z; GPS glitch, bad accel
    assert [es[k] for k in ("reset_count_vel_ne", "reset_count_vel_d", "reset_count_pos_ne", "reset_count_pod_d")] \
        == [5, 6, 3, 4]
    assert np.isnan(es["tas_test_ratio"]) and es["time_slip"] == 0.0
    tr = {k: v[-1] for k, v in u.get_dataset("estimator_innovation_test_ratios").data.items()}
    assert [tr[k] for k in ("gps_hvel[0]", "gps_hvel[1]", "gps_vvel", "gps_hpos[0]", "gps_vpos", "baro_vpos",
                            "mag_field[2]")] == [0.25, 0.25, 0.25, 1.5625, 0.140625, 0.0625, 0.015625]
    assert np.isnan(tr["heading"]) and np.isnan(tr["ev_hpos[0]"])
