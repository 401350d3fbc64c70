import math

import numpy as np
import pytest

from paced5g_control.delay_estimator import make_delay_estimator

METHODS = ("cumulative", "ewma", "window")


def _jittery(n, seed=1, mean=0.067, spread=0.02):
    return np.random.default_rng(seed).uniform(mean - spread, mean + spread, n)


def test_eq5_is_the_running_arithmetic_mean():
    est = make_delay_estimator({"method": "cumulative"})
    samples = _jittery(300)
    for k, s in enumerate(samples):
        est.update(s)
        assert est.tau_hat == pytest.approx(np.mean(samples[:k + 1]), abs=1e-12)
    assert est.samples == 300 and est.rejected == 0


def test_prior_holds_until_the_first_sample_then_is_forgotten():
    for method in METHODS:
        est = make_delay_estimator({"method": method, "prior": 0.1})
        assert est.tau_hat == 0.1
        assert est.update(0.05) == pytest.approx(0.05)
    assert make_delay_estimator({}).tau_hat == 0.0  # eq. 5: tau(0) = 0


def test_ewma_step_response_is_geometric():
    w = 0.1
    est = make_delay_estimator({"method": "ewma", "ewma_weight": w, "outlier_k": 0})
    for _ in range(5):
        est.update(0.05)
    assert est.tau_hat == pytest.approx(0.05)
    for n in range(1, 31):
        est.update(0.08)
        assert est.tau_hat == pytest.approx(0.08 - 0.03 * (1 - w) ** n, rel=1e-9)


def test_window_is_the_mean_of_the_last_n_accepted():
    est = make_delay_estimator({"method": "window", "window": 10})
    samples = _jittery(50, seed=2)
    for k, s in enumerate(samples):
        est.update(s)
        assert est.tau_hat == pytest.approx(np.mean(samples[max(0, k - 9):k + 1]), abs=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_absurd_samples_are_rejected_and_counted(method):
    est = make_delay_estimator({"method": method})
    for s in _jittery(40, seed=3):
        est.update(s)
    before = est.tau_hat
    # 5 s after an outage (above max_delay), 0.6 s (robust outlier), NaN, inf, a future stamp
    for bad in (5.0, 0.6, float("nan"), float("inf"), -0.01):
        assert est.update(bad) == before
    assert est.rejected == 5 and est.samples == 40
    assert est.rejected_by == {"above_max": 1, "outlier": 1, "non_finite": 2, "negative": 1}
    assert 0.047 < est.tau_hat < 0.087  # not wrecked


def test_a_lasting_change_of_the_link_is_followed():
    est = make_delay_estimator({"method": "window", "window": 20, "outlier_history": 50})
    for s in _jittery(60, seed=4, spread=0.003):
        est.update(s)
    accepted_at = None
    for n, s in enumerate(_jittery(100, seed=5, mean=0.150, spread=0.003)):
        est.update(s)
        if accepted_at is None and est.last_reason is None:
            accepted_at = n
    assert accepted_at is not None and accepted_at <= 26  # ~ half the reference history
    assert est.tau_hat == pytest.approx(0.150, abs=0.004)


def test_outlier_gate_can_be_switched_off_but_max_delay_still_holds():
    est = make_delay_estimator({"method": "cumulative", "outlier_k": 0, "max_delay": 1.0})
    for _ in range(20):
        est.update(0.067)
    est.update(0.6)
    assert est.samples == 21 and est.tau_hat == pytest.approx((20 * 0.067 + 0.6) / 21)
    est.update(5.0)
    assert est.rejected_by["above_max"] == 1 and est.samples == 21


def test_first_samples_are_not_gated():
    est = make_delay_estimator({"outlier_min_samples": 10})
    est.update(0.3)
    assert est.samples == 1 and est.tau_hat == 0.3


@pytest.mark.parametrize("cfg", [{"method": "median"}, {"windw": 3}, {"prior": -1}, {"prior": math.nan},
                                 {"method": "ewma", "ewma_weight": 0}, {"method": "window", "window": 0},
                                 {"max_delay": 0}])
def test_bad_settings_raise(cfg):
    with pytest.raises(ValueError):
        make_delay_estimator(cfg)


def test_status_reports_counters():
    est = make_delay_estimator({"method": "ewma"})
    est.update(0.05)
    est.update(float("nan"))
    s = est.status()
    assert s["method"] == "ewma" and s["samples"] == 1 and s["rejected_non_finite"] == 1
