"""MAVSDK-Python's goto.py, as it reaches the vehicle: takeoff, Hold a second into the climb, then a go-to.

The example arms, takes off, waits one second, then calls ``goto_location``
to a point about 190 m west and 20 m up; MAVSDK first switches to Hold
(DO_SET_MODE 129/4/3), then sends DO_REPOSITION as COMMAND_INT (frame
GLOBAL_INT, param2 = 1, z AMSL). Replayed with pymavlink on the stepped
vehicle, on the true state and on the EKF with the simulated sensors: the
vehicle climbs to home + 20 m, reaches the point within 1 m and holds there,
its estimate within 0.5 m of the truth throughout.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from link.geodesy import DEFAULT_HOME, Home
from sitl.api import Vehicle

HOME = Home(*DEFAULT_HOME)
TARGET = np.array([0.0, -190.0, -20.0])  # m, NED about home


@pytest.mark.slow
@pytest.mark.parametrize("options", [dict(estimator="truth"), dict(estimator="ekf", sensors=True)],
                         ids=["truth", "ekf"])
def test_goto_py_climbs_flies_there_and_holds(options):
    with Vehicle(**options) as v:
        g, m = v.gcs, v.gcs.mavlink
        g.command_long(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10000)  # the estimate
        assert g.arm().result == m.MAV_RESULT_ACCEPTED
        assert g.takeoff().result == m.MAV_RESULT_ACCEPTED
        v.run_for(1.0)
        assert g.set_mode(4, 3).result == m.MAV_RESULT_ACCEPTED  # MAVSDK: Hold first
        lat, lon, alt = HOME.to_geodetic(*TARGET)
        ack = g.command_int(m.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, math.nan, frame=m.MAV_FRAME_GLOBAL_INT,
                            x=round(lat * 1e7), y=round(lon * 1e7), z=alt)
        assert ack.result == m.MAV_RESULT_ACCEPTED
        estimates = []
        for _ in range(130):
            v.run_for(0.5)
            estimates += [(e.time_boot_ms / 1000.0, e.x, e.y, e.z) for e in g.drain()
                          if e.get_type() == "LOCAL_POSITION_NED"]
        rec = v.record()
        t = rec["t"]
        pos = np.column_stack([rec["pos_n"], rec["pos_e"], rec["pos_d"]])
        assert np.linalg.norm(pos[-1] - TARGET) < 1.0  # there
        last_20s = t > t[-1] - 20.0
        assert np.linalg.norm(pos[last_20s] - TARGET, axis=1).max() < 1.0  # and holding there
        assert pos[:, 2].min() > TARGET[2] - 1.0 and pos[t > 3.0, 2].max() < 0.0  # never above 21 m, never down
        assert len(estimates) > 50
        err = [np.linalg.norm(pos[int(np.searchsorted(t, tb) if tb <= t[-1] else -1)] - (x, y, z))
               for tb, x, y, z in estimates]
        assert max(err) < 0.5, max(err)  # the estimate with the vehicle throughout
        assert v.status.mode == 4 and v.status.armed  # Hold (the controller's Mode.HOLD), armed
