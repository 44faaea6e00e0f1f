"""The latency predictor against the plant's own integration of the same commands."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.nominal_vehicle import PAPER_VEHICLE
from offboard.predictor import predict_state
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.true_vehicle import load_vehicle_model


def test_prediction_matches_the_vehicle_flying_the_same_commands():
    truth = load_vehicle_model()
    quad = Quadrotor(truth, Perturbations(), 1000.0, p0_ned=(0.0, 0.0, -2.0), yaw0_rad=0.3,
                     v0_ned=(0.5, -0.2, 0.1), w0_body=(0.2, -0.1, 0.3))  # fmt: skip
    quad.set_command(4.905, (0.0, 0.0, 0.0))
    quad.advance(0.2)  # motors settled on the command (first-order lag)
    s = quad.truth()
    commands = [(4.9 + 0.1 * k, (0.002 * k, -0.001 * k, 0.0005)) for k in range(4)]
    ahead = predict_state(
        (tuple(s.p_ned), tuple(s.v_ned), tuple(s.q), tuple(s.w_body)), commands, 0.01,
        PAPER_VEHICLE, applied=(4.905, (0.0, 0.0, 0.0)),
    )  # fmt: skip
    for thrust, tau in commands:
        quad.set_command(thrust, tau)
        quad.advance(0.01)
    e = quad.truth()
    np.testing.assert_allclose(ahead[0], e.p_ned, atol=1e-5)
    np.testing.assert_allclose(ahead[1], e.v_ned, atol=1e-4)
    assert abs(abs(np.dot(ahead[2], e.q)) - 1.0) < 1e-8
    np.testing.assert_allclose(ahead[3], e.w_body, atol=1e-3)


def test_no_commands_no_prediction_and_never_below_ground():
    state = ((1.0, 2.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    assert predict_state(state, [], 0.01, PAPER_VEHICLE) == state
    ground = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    p, v, _, _ = predict_state(ground, [(0.0, (0.0, 0.0, 0.0))] * 5, 0.01, PAPER_VEHICLE)
    assert p[2] == 0.0 and v[2] <= 0.0


@pytest.mark.parametrize("latency_s", [-0.01, float("nan"), 0.6])
def test_bad_latency_is_refused(latency_s):
    from offboard.runner import OffboardConfig

    with pytest.raises(ValueError, match="latency_s"):
        OffboardConfig(latency_s=latency_s)
