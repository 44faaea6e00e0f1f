"""LQR weights (Table 1) and the gains of the two LTI systems reached by the Lyapunov
transformations: Eq. 11 (position) and Eq. 62 (attitude with quaternion integral)."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

Diag3 = tuple[float, float, float]


@dataclass(frozen=True)
class Gains:
    """LQR weights. Defaults are the paper's Table 1, read as conventions note 4 says:
    R_p = 110 I, R_q = 92 I and Q_eta = diag(8, 8, 8) x 10 = 80 I."""

    Q_p: Diag3 = (5e3, 5e3, 2.5e3)
    Q_v: Diag3 = (3e3, 3e3, 3e3)
    Q_eta: Diag3 = (80.0, 80.0, 80.0)
    R_p: float = 110.0
    Q_q: Diag3 = (65e4, 65e4, 150e4)
    Q_w: Diag3 = (5e4, 5e4, 2e4)
    Q_qi: Diag3 = (30e5, 30e5, 30e5)
    R_q: float = 92.0

    def __post_init__(self) -> None:
        for name in ("Q_p", "Q_v", "Q_eta", "Q_q", "Q_w", "Q_qi"):
            v = getattr(self, name)
            if len(v) != 3 or not all(np.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"gain weight {name} must be 3 finite values >= 0, got {v}")
        for name in ("R_p", "R_q"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"gain weight {name} must be finite and > 0, got {v}")


PAPER_GAINS = Gains()


def position_system() -> tuple[np.ndarray, np.ndarray]:
    """(A_l, B_l) of Eq. 11: x = [x_p, x_v, x_eta], x_p' = x_v, x_v' = u, x_eta' = x_p."""
    I, Z = np.eye(3), np.zeros((3, 3))
    A = np.block([[Z, I, Z], [Z, Z, Z], [I, Z, Z]])
    B = np.vstack([Z, I, Z])
    return A, B


def attitude_system() -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of Eq. 62: x_q' = x_w / 2, x_w' = tau_l, e_qi' = x_q."""
    I, Z = np.eye(3), np.zeros((3, 3))
    A = np.block([[Z, 0.5 * I, Z], [Z, Z, Z], [I, Z, Z]])
    B = np.vstack([Z, I, Z])
    return A, B


@dataclass(frozen=True)
class LqrGains:
    """Steady-state LQR gains, each 3x3: position (K_p, K_v, K_eta) of Eq. 10 and attitude
    (K_xq, K_xw, K_eqi) of Eq. 63, with the Riccati solutions P_pos (9x9) and P_att (9x9)."""

    K_p: np.ndarray
    K_v: np.ndarray
    K_eta: np.ndarray
    K_xq: np.ndarray
    K_xw: np.ndarray
    K_eqi: np.ndarray
    P_pos: np.ndarray
    P_att: np.ndarray


def lqr_gains(gains: Gains = PAPER_GAINS) -> LqrGains:
    """Solve the two algebraic Riccati equations with python-control (conventions note 3: Eq. 50
    is the ARE, not a Lyapunov equation)."""
    A, B = position_system()
    Q = np.diag([*gains.Q_p, *gains.Q_v, *gains.Q_eta])
    K_pos, P_pos, _ = control.lqr(A, B, Q, gains.R_p * np.eye(3))
    A, B = attitude_system()
    Q = np.diag([*gains.Q_q, *gains.Q_w, *gains.Q_qi])
    K_att, P_att, _ = control.lqr(A, B, Q, gains.R_q * np.eye(3))
    K_pos, K_att = np.asarray(K_pos), np.asarray(K_att)
    return LqrGains(
        K_p=K_pos[:, 0:3],
        K_v=K_pos[:, 3:6],
        K_eta=K_pos[:, 6:9],
        K_xq=K_att[:, 0:3],
        K_xw=K_att[:, 3:6],
        K_eqi=K_att[:, 6:9],
        P_pos=np.asarray(P_pos),
        P_att=np.asarray(P_att),
    )
