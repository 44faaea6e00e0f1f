"""What the offboard sends each sample, by ``--output`` (pure, no I/O).

* ``actuators`` (default): the paper's full controller, thrust and body torques as a
  SET_ACTUATOR_CONTROL_TARGET (PX4 <= 1.13, plant-sitl).
* ``attitude``: the paper's desired attitude q_d (Eq. 34's thrust direction and the reference
  heading) with its rates omega_d as feed-forward, and the position loop's thrust, as a
  SET_ATTITUDE_TARGET: the vehicle's own attitude loop does the rest.
* ``rates``: body rates omega_cmd = omega_d - 2 K_ATT sgn(q4e) e_q (e_q, q4e: the paper's
  attitude error, Eq. 37; a proportional attitude loop on the error quaternion whose
  feed-forward is the paper's omega_d) and the thrust, as a SET_ATTITUDE_TARGET with the
  attitude ignored: the vehicle's own rate loop does the rest.

Thrust travels normalised as PX4 takes it: the fraction of the maximum collective thrust of the
nominal vehicle (its file's ``thrust_max_n``), clipped to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OUTPUTS = ("actuators", "attitude", "rates")
K_ATT_PER_S = 6.0
"""Gain of the ``rates`` output's attitude loop (1/s): a third of the bandwidth of the rate loop
it commands (plant-sitl's: 2 zeta omega = 19 1/s), so that the two loops stay apart."""


@dataclass(frozen=True)
class AttitudeOutput:
    """One SET_ATTITUDE_TARGET: attitude (None: rates only), body rates (rad/s, FRD), thrust
    as a fraction of the maximum."""

    q_xyzw: tuple[float, float, float, float] | None
    w_body_rad_s: tuple[float, float, float]
    thrust: float


def attitude_output(
    output: str,
    thrust_n: float,
    thrust_max_n: float,
    q_d: np.ndarray,
    omega_d: np.ndarray,
    e_q: np.ndarray,
    q4e: float,
) -> AttitudeOutput:
    """The SET_ATTITUDE_TARGET of the ``attitude`` or ``rates`` output for one controller
    step (module docstring)."""
    thrust = min(max(float(thrust_n) / float(thrust_max_n), 0.0), 1.0)
    w_d = tuple(float(c) for c in omega_d)
    if output == "attitude":
        return AttitudeOutput(tuple(float(c) for c in q_d), w_d, thrust)
    if output != "rates":
        raise ValueError(f"output must be one of {', '.join(OUTPUTS[1:])}, not {output!r}")
    sign = 1.0 if q4e >= 0.0 else -1.0
    w = tuple(w_d[i] - 2.0 * K_ATT_PER_S * sign * float(e_q[i]) for i in range(3))
    if not all(math.isfinite(c) for c in w):
        raise ValueError(f"body rates {w} are not finite")
    return AttitudeOutput(None, w, thrust)
