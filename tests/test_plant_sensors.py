"""Sensor noise statistics, biases and seed reproducibility."""

import dataclasses

import numpy as np
import pytest

from plant_sitl import Quadrotor, SensorModel, SensorNoise, load_vehicle_model
from plant_sitl.rotation import quat_from_rotvec, quat_multiply

VEH = load_vehicle_model()
N_SAMPLES = 20000


def _flying_truth():
    quad = Quadrotor(VEH, p0_ned=(1.0, -2.0, -1.5), v0_ned=(0.3, 0.1, -0.2), w0_body=(0.1, 0, 0))
    quad.set_command(5.0, (0.001, 0.0, 0.0))
    quad.advance(0.05)
    return quad.truth()


def test_perfect_sensors_return_the_truth() -> None:
    tr = _flying_truth()
    s = SensorModel(SensorNoise.none()).sample(tr)
    assert s.t_s == tr.t_s
    np.testing.assert_array_equal(s.p_ned, tr.p_ned)
    np.testing.assert_array_equal(s.v_ned, tr.v_ned)
    np.testing.assert_array_equal(s.q, tr.q)
    np.testing.assert_array_equal(s.gyro_rad_s, tr.w_body)
    np.testing.assert_array_equal(s.accel_m_s2, tr.specific_force_body)


def test_noise_statistics_and_biases_match_the_vehicle_file() -> None:
    noise = SensorNoise.from_vehicle(VEH)
    assert noise.position_m == 0.0015 and noise.accel_bias_m_s2 == (0.03, -0.02, 0.04)
    tr = _flying_truth()
    model = SensorModel(noise, seed=3)
    samples = [model.sample(tr) for _ in range(N_SAMPLES)]
    q_conj = tr.q * np.array([-1, -1, -1, 1])
    channels = {
        "position": (np.array([s.p_ned for s in samples]) - tr.p_ned, noise.position_m, (0, 0, 0)),
        "velocity": (
            np.array([s.v_ned for s in samples]) - tr.v_ned,
            noise.velocity_m_s,
            (0, 0, 0),
        ),
        "attitude": (
            # small rotation q_true* ⊗ q_meas: its vector part is half the rotation vector
            2 * np.array([quat_multiply(q_conj, s.q)[:3] for s in samples]),
            noise.attitude_rad,
            (0, 0, 0),
        ),
        "gyro": (
            np.array([s.gyro_rad_s for s in samples]) - tr.w_body,
            noise.gyro_rad_s,
            noise.gyro_bias_rad_s,
        ),
        "accel": (
            np.array([s.accel_m_s2 for s in samples]) - tr.specific_force_body,
            noise.accel_m_s2,
            noise.accel_bias_m_s2,
        ),
    }
    for name, (err, sigma, bias) in channels.items():
        assert sigma > 0, name
        np.testing.assert_allclose(
            err.mean(axis=0), bias, atol=5 * sigma / np.sqrt(N_SAMPLES), err_msg=name
        )
        np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.04, err_msg=name)
        corr = np.corrcoef(err.T)
        np.testing.assert_allclose(corr, np.eye(3), atol=0.05, err_msg=name)
    for s in samples[:100]:
        assert np.linalg.norm(s.q) == pytest.approx(1.0, abs=1e-14)


def test_same_seed_same_noise_other_seed_other_noise() -> None:
    tr = _flying_truth()
    noise = SensorNoise.from_vehicle(VEH)
    a, b, c = SensorModel(noise, seed=7), SensorModel(noise, seed=7), SensorModel(noise, seed=8)
    for _ in range(10):
        sa, sb, sc = a.sample(tr), b.sample(tr), c.sample(tr)
        for field in ("p_ned", "v_ned", "q", "gyro_rad_s", "accel_m_s2"):
            np.testing.assert_array_equal(getattr(sa, field), getattr(sb, field))
            assert not np.array_equal(getattr(sa, field), getattr(sc, field))


def test_bias_only_is_constant() -> None:
    tr = _flying_truth()
    noise = dataclasses.replace(SensorNoise.none(), gyro_bias_rad_s=(0.01, 0.0, -0.02))
    model = SensorModel(noise)
    for _ in range(5):
        np.testing.assert_allclose(
            model.sample(tr).gyro_rad_s, tr.w_body + np.array([0.01, 0.0, -0.02])
        )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(position_m=-0.001), "position_m"),
        (dict(gyro_rad_s=float("nan")), "gyro_rad_s"),
        (dict(accel_bias_m_s2=(0.1, 0.2)), "accel_bias_m_s2"),
        (dict(gyro_bias_rad_s=(0.1, float("inf"), 0.0)), "gyro_bias_rad_s"),
    ],
)
def test_bad_noise_is_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SensorNoise(**kwargs)


def test_noisy_sample_is_truth_plus_the_seeded_draw() -> None:
    """The sample, rebuilt the slow way from the same draws: truth + bias + sigma * N(0, 1) and
    q ⊗ exp(delta), renormalised."""
    noise = dataclasses.replace(
        SensorNoise.from_vehicle(VEH), attitude_rad=0.05, gyro_bias_rad_s=(0.01, -0.02, 0.03)
    )
    tr = _flying_truth()
    model, rng = SensorModel(noise, seed=11), np.random.default_rng(11)
    bias = np.concatenate([np.zeros(9), noise.gyro_bias_rad_s, noise.accel_bias_m_s2])
    for _ in range(20):
        s = model.sample(tr)
        e = bias + noise.sigmas * rng.standard_normal(15)
        q = quat_multiply(tr.q, quat_from_rotvec(e[6:9]))
        np.testing.assert_allclose(s.q, q / np.linalg.norm(q), rtol=0.0, atol=1e-15)
        np.testing.assert_array_equal(s.p_ned, tr.p_ned + e[0:3])
        np.testing.assert_array_equal(s.v_ned, tr.v_ned + e[3:6])
        np.testing.assert_array_equal(s.gyro_rad_s, tr.w_body + e[9:12])
        np.testing.assert_array_equal(s.accel_m_s2, tr.specific_force_body + e[12:15])
