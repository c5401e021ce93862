"""What an estimator says about its own estimate: validity, accuracy, innovation test ratios, status and faults.

:class:`EstimatorHealth` is one frozen snapshot, made on demand by
``Estimator.health()`` (the failsafe reads it every
:data:`~controller.autopilot.failsafe.CHECK_S` of simulated time, the
ground status and the log when they publish): PX4's
``vehicle_local_position`` validity flags and accuracies, the
``estimator_status`` test ratios and the ``estimator_status_flags``
control-status and fault flags that mean something here, with the same
names. The validity flags are EKF2's (``ekf_helper.cpp``
``updateDeadReckoningStatus``, ``EKF2.cpp`` ``PublishLocalPosition``); the
commander's own checks on them (accuracy thresholds, the post-takeoff
navigation test) are the failsafe's (:mod:`controller.autopilot.failsafe`).

:data:`TRUTH` is the snapshot of the true state passed through: everything
valid, every accuracy zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EstimatorHealth", "TRUTH"]


@dataclass(frozen=True)
class EstimatorHealth:
    """One estimator's view of its estimate at ``t`` (module docstring). Ratios are EKF2's reported ones:
    ``|innovation| / (gate sqrt(S))``, > 1 rejected (NaN: the source is not in use)."""

    t: float  # s, simulated: the estimate's time
    # ---- PX4 vehicle_local_position / vehicle_global_position validity
    xy_valid: bool  # horizontal position
    z_valid: bool  # height
    v_xy_valid: bool  # horizontal velocity
    v_z_valid: bool  # vertical velocity
    global_valid: bool  # latitude, longitude and altitude (the local origin is home)
    attitude_valid: bool  # the attitude is propagated (IMU samples arrive)
    eph: float  # m, 1-sigma horizontal position accuracy (vehicle_local_position.eph)
    epv: float  # m, vertical
    evh: float  # m/s, horizontal velocity
    evv: float  # m/s, vertical velocity
    # ---- estimator_status test ratios, per sensor
    vel_test_ratio: float  # GNSS velocity (largest axis)
    pos_test_ratio: float  # GNSS horizontal position
    hgt_test_ratio: float  # the height reference (GNSS height; the barometer without it)
    baro_test_ratio: float
    mag_test_ratio: float
    # ---- estimator_status_flags (control status cs_*, faults fs_*, innovation rejections reject_*)
    cs_gnss_vel: bool = False  # GNSS velocity fusion on
    cs_gnss_pos: bool = False  # GNSS horizontal position fusion on
    cs_gps_hgt: bool = False  # GNSS height fusion on
    cs_baro_hgt: bool = False  # barometer height fusion on
    cs_inertial_dead_reckoning: bool = False  # no horizontal velocity or position fused for EKF2's 1 s
    cs_vehicle_at_rest: bool = False  # landed: the zero-velocity constraint may apply
    cs_baro_fault: bool = False  # the barometer has failed (stopped for the flight)
    cs_gnss_hgt_fault: bool = False
    fs_bad_acc_vertical: bool = False  # the vertical accelerometer disagrees with the height sources
    fs_bad_acc_clipping: bool = False  # the accelerometer clips more than half the time
    reject_hor_vel: bool = False  # the latest GNSS velocity failed its test
    reject_hor_pos: bool = False
    reject_ver_pos: bool = False  # the latest GNSS height failed its test
    reject_baro: bool = False
    # ---- resets (vehicle_local_position *_reset_counter and the latest change)
    xy_reset_counter: int = 0
    z_reset_counter: int = 0
    vxy_reset_counter: int = 0
    vz_reset_counter: int = 0
    delta_xy: tuple[float, float] = (0.0, 0.0)  # m
    delta_z: float = 0.0  # m
    delta_vxy: tuple[float, float] = (0.0, 0.0)  # m/s
    delta_vz: float = 0.0  # m/s
    # ---- ages, s (1e9: never)
    since_gnss_pos: float = 0.0  # s since the GNSS horizontal position was fused
    since_gnss_vel: float = 0.0
    since_height: float = 0.0  # s since any height source was fused
    since_imu: float = 0.0  # s since the last IMU sample was propagated

    @property
    def position_valid(self) -> bool:
        """Horizontal and vertical position both valid (what the position modes need)."""
        return self.xy_valid and self.z_valid

    def problems(self) -> list[str]:
        """Short words for what is not valid, for a STATUSTEXT."""
        out = []
        for ok, word in ((self.attitude_valid, "attitude"), (self.xy_valid, "horizontal position"),
                         (self.z_valid, "height"), (self.v_xy_valid, "horizontal velocity"),
                         (self.v_z_valid, "vertical velocity")):
            if not ok:
                out.append(word)
        return out


_NAN = math.nan
#: The true state passed through: always valid, exact.
TRUTH = EstimatorHealth(t=_NAN, xy_valid=True, z_valid=True, v_xy_valid=True, v_z_valid=True, global_valid=True,
                        attitude_valid=True, eph=0.0, epv=0.0, evh=0.0, evv=0.0, vel_test_ratio=0.0,
                        pos_test_ratio=0.0, hgt_test_ratio=0.0, baro_test_ratio=0.0, mag_test_ratio=0.0,
                        cs_gnss_vel=True, cs_gnss_pos=True, cs_gps_hgt=True, cs_baro_hgt=True)
