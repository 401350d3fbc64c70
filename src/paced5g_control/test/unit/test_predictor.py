import numpy as np
import pytest

from paced5g_control.model import integrate
from paced5g_control.params import ModelParams
from paced5g_control.predictor import (
    NoPredictor,
    PaperPredictor,
    RolloutPredictor,
    make_predictor,
    predict_obstacle,
    predict_obstacle_ballistic,
)

P = ModelParams()
X0 = np.array([0.2, 1.0, 0.8, 0.5, -0.1, 0.05, 0.05, -0.1])
U0 = np.array([P.hover_thrust * 1.05, 0.1, 0.12])
FINE = 0.0005  # reference integration step [s]


def _truth(x, inputs, tau):
    """Fine RK4 through the inputs, the last extended: what every predictor approximates."""
    remaining = tau
    for i, (u, d) in enumerate(inputs):
        step = remaining if i == len(inputs) - 1 else min(d, remaining)
        x = integrate(x, u, P, step, FINE)
        remaining -= step
        if remaining <= 0:
            break
    return x


def _varying(n=8, ts=1.0 / 30):
    rng = np.random.default_rng(7)
    return [(U0 + rng.normal(0, [0.02, 0.08, 0.08]), ts) for _ in range(n)]


@pytest.mark.parametrize("tau", [0.01, 0.033, 0.067, 0.1, 0.15, 0.25])
def test_rollout_matches_integration_constant_input(tau):
    x = RolloutPredictor(P).predict(X0, tau, [(U0, 1.0)])
    np.testing.assert_allclose(x, _truth(X0, [(U0, 1.0)], tau), atol=1e-7)


@pytest.mark.parametrize("tau", [0.02, 0.067, 0.15, 0.4])
def test_rollout_matches_integration_varying_inputs(tau):
    inputs = _varying()  # 8 x 33 ms: longer than tau for small tau, extended for 0.4 s
    x = RolloutPredictor(P).predict(X0, tau, inputs)
    np.testing.assert_allclose(x, _truth(X0, inputs, tau), atol=1e-7)


def test_rollout_uses_every_input_in_order():
    inputs = _varying(4)
    a = RolloutPredictor(P).predict(X0, 0.12, inputs)
    b = RolloutPredictor(P).predict(X0, 0.12, inputs[::-1])
    assert np.abs(a - b).max() > 1e-4


def _paper_errors(tau, inputs):
    xp = PaperPredictor(P).predict(X0, tau, inputs)
    xt = _truth(X0, inputs[:1], tau)  # the paper predictor sees only the first input
    return np.abs(xp - xt)


def test_paper_predictor_small_error_for_small_tau_growing_quadratically():
    inputs = [(U0, 1.0)]
    e1, e2, e4 = (_paper_errors(t, inputs) for t in (0.0167, 0.0333, 0.0667))
    assert e1[:3].max() < 2e-4 and e1[3:6].max() < 2e-3 and e1[6:].max() < 2e-3
    # one implicit Euler step: local error O(tau^2) in every component
    for a, b in ((e1, e2), (e2, e4)):
        ratio = b.max() / a.max()
        assert 3.0 < ratio < 5.0, ratio


def test_paper_predictor_uses_only_the_first_input():
    inputs = _varying(5)
    a = PaperPredictor(P).predict(X0, 0.1, inputs)
    b = PaperPredictor(P).predict(X0, 0.1, inputs[:1] + [(P.hover_input(), 1.0)] * 4)
    np.testing.assert_array_equal(a, b)


def test_paper_corrected_equations_by_hand():
    tau, phi_d, theta_d, F = 0.067, 0.1, -0.08, P.hover_thrust * 1.1
    x0 = np.array([1.0, 2.0, 0.8, 0.3, -0.2, 0.1, 0.0, 0.0])  # level: U = [0, 0, F]
    x = PaperPredictor(P).predict(x0, tau, [(np.array([F, phi_d, theta_d]), 1.0)])
    d = np.array(P.drag)
    acc = np.array([0.0, 0.0, F / P.mass - P.gravity])
    v_new = (x0[3:6] + acc * tau) / (1 + d * tau)                    # eq. 10 corrected
    np.testing.assert_allclose(x[3:6], v_new, rtol=1e-12)
    np.testing.assert_allclose(x[0:3], x0[0:3] + x0[3:6] * tau, rtol=1e-12)  # eq. 11, old v
    assert x[6] == pytest.approx(P.k_phi / P.alpha_phi * phi_d * tau / (1 + tau / P.alpha_phi))
    assert x[7] == pytest.approx(P.k_theta / P.alpha_theta * theta_d * tau / (1 + tau / P.alpha_theta))
    # the paper's literal eq. 13, (phi - K/alpha phi_d) tau / (1 + tau/alpha), would move the
    # roll AWAY from the command; the corrected one moves toward it, like the exact solution
    exact = P.k_phi * phi_d * (1 - np.exp(-tau / P.alpha_phi))
    literal = (x0[6] - P.k_phi / P.alpha_phi * phi_d) * tau / (1 + tau / P.alpha_phi)
    assert np.sign(literal) == -np.sign(exact)
    # implicit Euler of a first-order lag: relative error about h/2, h = tau/alpha
    assert np.sign(x[6]) == np.sign(exact) and abs(x[6] - exact) < 0.5 * tau / P.alpha_phi * exact


def test_paper_position_velocity_variants():
    inputs = [(U0, 1.0)]
    truth = _truth(X0, inputs, 0.1)[:3]
    err = {m: np.linalg.norm(PaperPredictor(P, m).predict(X0, 0.1, inputs)[:3] - truth)
           for m in PaperPredictor.POSITION_VELOCITY}
    assert err["mean"] < err["old"] and err["mean"] < err["new"]


def test_tau_zero_and_none_predictor_are_identities():
    for name in ("none", "paper", "rollout"):
        np.testing.assert_array_equal(make_predictor(name, P).predict(X0, 0.0, [(U0, 1.0)]), X0)
    np.testing.assert_array_equal(NoPredictor(P).predict(X0, 0.1, [(U0, 1.0)]), X0)


def test_no_inputs_means_hover():
    hover = np.array([0.0, 1.0, 0.8, 0, 0, 0, 0, 0])
    for pred in (PaperPredictor(P), RolloutPredictor(P)):
        np.testing.assert_allclose(pred.predict(hover, 0.1, []), hover, atol=1e-12)


@pytest.mark.parametrize("args", [
    (np.r_[X0[:7], np.nan], 0.1, []), (X0, -0.01, []), (X0, np.inf, []), (X0[:7], 0.1, []),
    (X0, 0.1, [(np.array([np.nan, 0, 0]), 0.1)]), (X0, 0.1, [(U0, -1.0)]), (X0, 0.1, [(U0[:2], 0.1)]),
])
def test_invalid_inputs_raise(args):
    for pred in (PaperPredictor(P), RolloutPredictor(P)):
        with pytest.raises(ValueError):
            pred.predict(*args)


def test_unknown_predictor_name():
    with pytest.raises(ValueError):
        make_predictor("kalman", P)


def test_obstacle_ballistic_is_exact_and_euler_misses_g_tau2_over_2():
    p, v = np.array([1.0, -2.0, 1.5]), np.array([-2.0, 3.0, 4.0])
    for tau in (0.033, 0.1, 0.3):
        # closed-form free fall, written out per axis
        t_p = [1.0 - 2.0 * tau, -2.0 + 3.0 * tau, 1.5 + 4.0 * tau - 0.5 * 9.81 * tau ** 2]
        t_v = [-2.0, 3.0, 4.0 - 9.81 * tau]
        pb, vb = predict_obstacle_ballistic(p, v, tau)
        np.testing.assert_allclose(pb, t_p, rtol=1e-12)
        np.testing.assert_allclose(vb, t_v, rtol=1e-12)
        pe, ve = predict_obstacle(p, v, tau)
        np.testing.assert_allclose(ve, t_v, rtol=1e-12)
        np.testing.assert_allclose(pb - pe, [0, 0, -0.5 * 9.81 * tau ** 2], atol=1e-12)
    with pytest.raises(ValueError):
        predict_obstacle(p, [np.nan, 0, 0], 0.1)
