"""The CSV log schemas: what the offboard writes (``flown.csv``) and what the vehicle writes
(``truth.csv``), read by ``quad-demo``, the tests and the plots. Times are vehicle time in s
(the HIGHRES_IMU stamps), positions NED in m, body quantities FRD, quaternions scalar last."""

from __future__ import annotations

FLIGHT_LOG_COLUMNS: tuple[str, ...] = (
    "t_s", "t_mission_s", "active",
    "ref_x_m", "ref_y_m", "ref_z_m", "ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s", "ref_yaw_rad",
    "est_x_m", "est_y_m", "est_z_m",
    "est_vx_body_m_s", "est_vy_body_m_s", "est_vz_body_m_s",
    "est_qx", "est_qy", "est_qz", "est_qw",
    "est_wx_rad_s", "est_wy_rad_s", "est_wz_rad_s",
    "qd_x", "qd_y", "qd_z", "qd_w",
    "thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm",
    "saturated",
)  # fmt: skip
"""The offboard's flight log, one row per answered sample: the reference it flew, its state
estimate, the desired attitude q_d and the command it sent."""

TRUTH_LOG_COLUMNS: tuple[str, ...] = (
    "t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "qx", "qy", "qz", "qw", "wx_rad_s", "wy_rad_s", "wz_rad_s",
    "thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm",
    "m1_n", "m2_n", "m3_n", "m4_n", "armed", "on_ground",
)  # fmt: skip
"""The vehicle's truth log: true state (NED, FRD, simulated time), the applied command, the
clipped motor set-points (N) and the flags."""
