"""One sensor sample of the vehicle as the rest of the offboard sees it: SI units, the frames
of ``docs/conventions.md``, stamped with vehicle time.

Pure (a frozen dataclass, numpy only): the MAVLink edge (``offboard.link``) builds it from
HIGHRES_IMU, LOCAL_POSITION_NED and ATTITUDE_QUATERNION, the in-process simulation
(``tools.simulation``) from the plant's sensor model, and both hand it to the one flight step
(``offboard.step``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Telemetry"]


@dataclass(frozen=True)
class Telemetry:
    """One sensor sample of the vehicle in SI units, project frames, stamped with vehicle time.

    ``stamp_us`` is HIGHRES_IMU's ``time_usec`` (µs), echoed in the actuator target computed
    from it; ``t_s`` the same time in s. ``p_ned`` (m) and ``v_ned`` (m/s) are NED from the
    vehicle's local origin, ``q`` the scalar-last attitude body FRD to NED, ``gyro_rad_s``
    (rad/s) and ``accel_m_s2`` (specific force, m/s²) body FRD."""

    stamp_us: int
    t_s: float
    p_ned: np.ndarray
    v_ned: np.ndarray
    q: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
