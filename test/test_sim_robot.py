"""Robot presets and the deterministic unicycle integration under speed and accel limits."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.sim.robot import integrate_pose, limit_twist, Limits, MODELS, PRESETS


def test_presets_match_the_interface_contract():
    assert (PRESETS['burger']['max_linear_speed'], PRESETS['burger']['max_angular_speed']) == (
        0.22, 2.84)
    assert (PRESETS['waffle_pi']['max_linear_speed'],
            PRESETS['waffle_pi']['max_angular_speed']) == (0.26, 1.82)
    assert PRESETS['paper'] == {'max_linear_speed': 0.8, 'max_angular_speed': 2.84,
                                'max_linear_accel': 1.0, 'max_angular_accel': 4.0,
                                'nominal_speed': 0.65}
    assert MODELS['burger'].footprint_radius == pytest.approx(0.124)


def test_twist_follows_command_within_acceleration_and_speed_limits():
    limits = Limits.from_preset('paper')
    velocity = (0.0, 0.0)
    history = []
    for _ in range(200):
        velocity = limit_twist(velocity, (5.0, -10.0), limits, 0.01)
        history.append(velocity)
    history = np.array(history)
    assert np.all(np.abs(np.diff(history[:, 0])) <= 1.0 * 0.01 + 1e-12)
    assert np.all(np.abs(np.diff(history[:, 1])) <= 4.0 * 0.01 + 1e-12)
    assert history[-1, 0] == pytest.approx(0.8) and history[-1, 1] == pytest.approx(-2.84)
    assert history[9, 0] == pytest.approx(0.1)


def test_non_finite_command_is_rejected():
    with pytest.raises(ValueError, match='non-finite'):
        limit_twist((0.0, 0.0), (math.nan, 0.0), Limits.from_preset('burger'), 0.1)


def test_exact_arc_integration_closes_a_circle_and_matches_fine_euler():
    pose = (1.0, 2.0, 0.3)
    for _ in range(100):
        pose = integrate_pose(pose, (0.5, 1.0), 2 * math.pi / 100)
    np.testing.assert_allclose(pose, (1.0, 2.0, 0.3), atol=1e-12)
    exact = integrate_pose((0.0, 0.0, 0.0), (0.4, 0.7), 1.0)
    euler = np.zeros(3)
    for _ in range(100000):
        euler += 1e-5 * np.array([0.4 * math.cos(euler[2]), 0.4 * math.sin(euler[2]), 0.7])
    np.testing.assert_allclose(exact, euler, atol=1e-5)
    assert integrate_pose((0.0, 0.0, 0.0), (1.0, 0.0), 2.0) == (2.0, 0.0, 0.0)
