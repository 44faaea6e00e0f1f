"""Values that travel between the controller and the code around it.

Frames and conventions are those of ``docs/conventions.md``: NED inertial frame, FRD body frame,
quaternions scalar-last ``[qx, qy, qz, qw]`` rotating body to NED.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _vec(x, n: int, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype == np.float64:
        return x  # already what it must be (the common case, checked first for speed)
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} elements, got shape {np.shape(x)}")
    return a


@dataclass(frozen=True)
class State:
    """Measured or estimated vehicle state, as the controller sees it.

    ``p_ned`` position (m, NED), ``v_body`` velocity in body FRD (m/s), ``q`` attitude
    (scalar-last, body to NED), ``w_body`` body rates (rad/s). ``v_dot_body`` and ``w_dot_body``
    are optional measurements or estimates of the body-frame derivatives (m/s², rad/s²): when
    None the controller uses its model of the vehicle. ``a_ext_ned`` is an optional estimate of
    the external acceleration (m/s², NED): what acts on the vehicle besides gravity and its own
    thrust (a load, a thrust loss, wind, drag), for a controller that feeds it forward.
    """

    p_ned: np.ndarray
    v_body: np.ndarray
    q: np.ndarray
    w_body: np.ndarray
    v_dot_body: np.ndarray | None = None
    w_dot_body: np.ndarray | None = None
    a_ext_ned: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_ned", _vec(self.p_ned, 3, "p_ned"))
        object.__setattr__(self, "v_body", _vec(self.v_body, 3, "v_body"))
        object.__setattr__(self, "q", _vec(self.q, 4, "q"))
        object.__setattr__(self, "w_body", _vec(self.w_body, 3, "w_body"))
        if self.v_dot_body is not None:
            object.__setattr__(self, "v_dot_body", _vec(self.v_dot_body, 3, "v_dot_body"))
        if self.w_dot_body is not None:
            object.__setattr__(self, "w_dot_body", _vec(self.w_dot_body, 3, "w_dot_body"))
        if self.a_ext_ned is not None:
            object.__setattr__(self, "a_ext_ned", _vec(self.a_ext_ned, 3, "a_ext_ned"))


@dataclass(frozen=True)
class Reference:
    """Desired trajectory sample (NED): position and its derivatives up to snap, yaw and rates."""

    p: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    jerk: np.ndarray = field(default_factory=lambda: np.zeros(3))
    snap: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    yaw_rate: float = 0.0
    yaw_acc: float = 0.0

    def __post_init__(self) -> None:
        for name in ("p", "v", "a", "jerk", "snap"):
            object.__setattr__(self, name, _vec(getattr(self, name), 3, name))
        for name in ("yaw", "yaw_rate", "yaw_acc"):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True)
class Command:
    """Actuation demanded from the vehicle: collective thrust (N, along -z body) and body torque
    (N·m, FRD). ``saturated`` tells whether any limit clipped the demand this step."""

    thrust_n: float
    torque_nm: np.ndarray
    saturated: bool = False
