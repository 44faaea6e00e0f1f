"""The combined-system stability conditions of Eq. 60, for a gain set.

The proof of Sec. 4 bounds the interconnection term Delta (Eq. 56) with the blocks of the position
Riccati solution P = [[P1, P2, P3], [P2^T, P4, P5], [P3^T, P5^T, P6]] (Eq. 54):
Upsilon_i = 4 sqrt(2) sqrt(2 + q4e²) Lambda_max(P_k) |theta| (Eq. 57), with k = 2, 4, 5 for
i = 1, 2, 3. P2 and P5 are not symmetric, so Lambda_max is read as the largest singular value
(the spectral norm, which is what bounds x^T P_k y). The worst case q4e² = 1 is used, and
|theta| = |g e3 - p_d''| is bounded by ``theta_max_m_s2``.

Under this reading Table 1's gains do not satisfy J3 > 0, and Sec. 4's advice runs the wrong way:
Upsilon_i grow with R_p (P grows with the input weight), so it is a smaller R_p, or a larger Q_q,
that makes the conditions hold (R_p <= 1 or Q_q >= 6.5e7 with the rest of Table 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gains import PAPER_GAINS, Gains, lqr_gains
from .position import GRAVITY_M_S2


@dataclass(frozen=True)
class StabilityReport:
    """J1, J2, J3 of Eq. 60 (all must be > 0, with Lambda_min(Q_q), Lambda_min(Q_w) > 0)."""

    J1: float
    J2: float
    J3: float
    upsilon: tuple[float, float, float]
    lambda_min_Q_q: float
    lambda_min_Q_w: float
    holds: bool

    def verdict(self) -> str:
        """One readable line saying whether the combined-system proof holds for these gains."""
        signs = ", ".join(
            f"{n} = {v:.4g} ({'ok' if v > 0 else 'FAILS'})"
            for n, v in (("J1", self.J1), ("J2", self.J2), ("J3", self.J3))
        )
        if self.holds:
            return f"Eq. 60 holds: exponential stability of the combined system is proved ({signs})"
        return (
            "Eq. 60 does not hold: the combined-system proof does not cover these gains "
            f"({signs}); the cascade is still ISS (Theorem 2), but retune following Sec. 4's "
            "procedure (Q_eta, Q_q, R_p for J1, then Q_v for J2, then Q_p for J3; a smaller R_p "
            "or a larger Q_q shrinks the Upsilon terms)"
        )


def stability_conditions(
    gains: Gains = PAPER_GAINS, theta_max_m_s2: float = GRAVITY_M_S2
) -> StabilityReport:
    """Evaluate Eq. 60 for ``gains`` with |g e3 - p_d''| <= ``theta_max_m_s2``."""
    P = lqr_gains(gains).P_pos
    P2, P4, P5 = P[0:3, 3:6], P[3:6, 3:6], P[3:6, 6:9]
    k = 4.0 * math.sqrt(2.0) * math.sqrt(3.0) * theta_max_m_s2
    u1, u2, u3 = (k * float(np.linalg.norm(Pk, 2)) for Pk in (P2, P4, P5))
    lq_p, lq_v, lq_eta = min(gains.Q_p), min(gains.Q_v), min(gains.Q_eta)
    lq_q, lq_w = min(gains.Q_q), min(gains.Q_w)
    J1 = lq_eta * lq_q - 0.25 * u3 * u3
    J2 = lq_v * J1 - 0.25 * lq_eta * u2 * u2
    J3 = lq_p * J2 - 0.25 * lq_v * lq_eta * u1 * u1
    holds = lq_q > 0 and lq_w > 0 and J1 > 0 and J2 > 0 and J3 > 0
    return StabilityReport(J1, J2, J3, (u1, u2, u3), lq_q, lq_w, holds)
