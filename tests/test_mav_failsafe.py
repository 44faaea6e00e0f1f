"""The vehicle's built-in modes (hold, controlled descent) flying the real plant dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from plant_sitl.autopilot import BuiltinAutopilot
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.true_vehicle import load_vehicle_model


def _fly(landing: bool, duration_s: float, p0=(0.3, -0.2, -1.5), yaw0=0.8, w0=(0.5, -0.4, 0.2)):
    vehicle = load_vehicle_model()
    quad = Quadrotor(vehicle, Perturbations(), 1000.0, p0, yaw0, w0_body=w0)
    ap = BuiltinAutopilot(vehicle.mass_kg, vehicle.inertia_kg_m2, vehicle.thrust_max_n,
                          vehicle.torque_max_nm)  # fmt: skip
    tr = quad.truth()
    ap.engage(landing, tr.p_ned, tr.q)
    log = []
    for _ in range(round(duration_s * 1000)):
        tr = quad.truth()
        thrust, torque = ap.update(tr.p_ned, tr.v_ned, tr.q, tr.w_body)
        assert 0.0 <= thrust <= vehicle.thrust_max_n and np.all(np.isfinite(torque))
        quad.set_command(thrust, torque)
        quad.advance(0.001)
        log.append((tr.p_ned.copy(), tr.q.copy(), tr.on_ground))
    return log


def test_descent_lands_below_the_start_point_keeping_heading():
    log = _fly(landing=True, duration_s=5.0)
    p_end, q_end, on_ground = log[-1]
    assert on_ground
    np.testing.assert_allclose(p_end[:2], [0.3, -0.2], atol=0.1)
    yaw = 2 * np.arctan2(q_end[2], q_end[3])
    assert yaw == pytest.approx(0.8, abs=0.05)
    speeds = np.diff([p[2] for p, _, _ in log]) * 1000
    assert max(speeds) < 1.0  # a controlled descent, not a fall


def test_hold_keeps_position_after_a_disturbed_start():
    log = _fly(landing=False, duration_s=4.0)
    p_end = log[-1][0]
    np.testing.assert_allclose(p_end, [0.3, -0.2, -1.5], atol=0.05)
