import math

import numpy as np
import pytest

from paced5g_control.model import dynamics, integrate
from paced5g_control.params import ModelParams


def test_hover_is_an_equilibrium():
    p = ModelParams()
    x = np.array([0.3, -0.2, 0.8, 0, 0, 0, 0, 0.0])
    np.testing.assert_allclose(dynamics(x, p.hover_input(), p), np.zeros(8), atol=1e-12)


def test_hand_computed_derivative():
    p = ModelParams(mass=0.03, drag=(0.1, 0.2, 0.3), alpha_phi=0.25, alpha_theta=0.2, k_phi=1.1, k_theta=0.9)
    phi, theta, F = 0.1, -0.2, 0.35
    x = np.array([0, 0, 1, 0.5, -0.4, 0.2, phi, theta])
    u = np.array([F, 0.05, 0.1])
    a = F / 0.03
    expect = [0.5, -0.4, 0.2,
              a * math.cos(phi) * math.sin(theta) - 0.1 * 0.5,
              -a * math.sin(phi) + 0.2 * 0.4,
              a * math.cos(phi) * math.cos(theta) - 9.81 - 0.3 * 0.2,
              (1.1 * 0.05 - phi) / 0.25,
              (0.9 * 0.1 - theta) / 0.2]
    np.testing.assert_allclose(dynamics(x, u, p), expect, rtol=1e-12)


def test_signs_pitch_to_plus_x_roll_to_minus_y():
    p = ModelParams()
    F = p.hover_thrust
    assert dynamics(np.r_[np.zeros(7), 0.1], [F, 0, 0], p)[3] > 0
    assert dynamics(np.r_[np.zeros(6), 0.1, 0], [F, 0, 0], p)[4] < 0


def test_casadi_and_numpy_agree():
    ca = pytest.importorskip("casadi")
    p = ModelParams()
    xs, us = ca.SX.sym("x", 8), ca.SX.sym("u", 3)
    f = ca.Function("f", [xs, us], [dynamics(xs, us, p)])
    x = np.array([1, 2, 3, 0.1, 0.2, -0.3, 0.05, -0.04])
    u = np.array([0.3, 0.1, -0.1])
    np.testing.assert_allclose(np.array(f(x, u)).ravel(), dynamics(x, u, p), rtol=1e-12)


def test_attitude_first_order_closed_form():
    p = ModelParams()
    x = integrate(np.zeros(8), [p.hover_thrust, 0.2, 0.0], p, 0.4)
    assert x[6] == pytest.approx(0.2 * (1 - math.exp(-0.4 / 0.2)), rel=1e-6)


def test_from_dict_validates():
    assert ModelParams.from_dict({"mass": 0.03, "drag": [0.1, 0.1, 0.1]}).mass == 0.03
    with pytest.raises(ValueError):
        ModelParams.from_dict({"mass": -1})
    with pytest.raises(ValueError):
        ModelParams.from_dict({"drag": [0.1]})
    with pytest.raises(ValueError, match="unknown parameter"):
        ModelParams.from_dict({"mas": 0.03})   # a typo is an error, not a silent nominal mass
