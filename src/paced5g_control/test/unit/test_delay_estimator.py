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
                                 {"max_delay": 0}, {"change_samples": 2}, {"change_floor": 0.0}, {"change_k": -1}])
def test_bad_settings_raise(cfg):
    with pytest.raises(ValueError):
        make_delay_estimator(cfg)


def test_status_reports_counters():
    est = make_delay_estimator({"method": "ewma"})
    est.update(0.05)
    est.update(float("nan"))
    s = est.status()
    assert s["method"] == "ewma" and s["samples"] == 1 and s["rejected_non_finite"] == 1 and s["changes"] == 0


# --- the change detector ------------------------------------------------------------------------

STEP_AT, STEP_FOR = 5.0, 3.0        # the mission's fault: 60 -> 320 ms for 3 s, commands at 30 Hz


def _step_link(fifo, seed=0, jitter=0.005, low=0.060, high=0.320, t_end=12.0):
    """(arrival, tau_new) of loop-backs in arrival order: sent every 1/30 s, delay low, high from
    STEP_AT for STEP_FOR seconds; fifo: a later one never overtakes (it waits: a queue drains)."""
    rng = np.random.default_rng(seed)
    out, last = [], -math.inf
    for k in range(int(t_end * 30)):
        t = k / 30.0
        d = high if STEP_AT <= t < STEP_AT + STEP_FOR else low
        arrival = t + max(0.0, d + rng.normal(0.0, jitter))
        if fifo:
            arrival = last = max(arrival, last)
        out.append((arrival, arrival - t))
    return sorted(out)


def _track(cfg, samples):
    est = make_delay_estimator(cfg)
    return est, [(a, est.update(x)) for a, x in samples]


def _settled_after(trace, t_first, target, tol=0.02, span=2.5):
    """Seconds from t_first until tau_hat stays within tol of target (for span seconds)."""
    bad = [a for a, th in trace if t_first <= a < t_first + span and abs(th - target) >= tol]
    return max(bad) - t_first if bad else 0.0


@pytest.mark.parametrize("fifo", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_a_delay_step_is_followed_within_half_a_second_both_ways(fifo, method):
    samples = _step_link(fifo)
    est, trace = _track({"method": method}, samples)
    up_first = STEP_AT + 0.320           # the first slow loop-back arrives one delay after the step
    down_first = STEP_AT + STEP_FOR + 0.060
    assert _settled_after(trace, up_first, 0.320) < 0.5
    assert _settled_after(trace, down_first, 0.060) < 0.5
    assert est.changes >= 2 and est.tau_hat == pytest.approx(0.060, abs=0.005)


def test_without_the_detector_eq5_is_exact_and_as_slow_as_in_the_mission():
    est = make_delay_estimator({"change_detection": False})
    accepted, trace = [], []
    for a, x in _step_link(fifo=True):
        est.update(x)
        if est.last_reason is None:
            accepted.append(x)
        # tau_hat is the arithmetic mean of the accepted samples, sample by sample
        assert est.tau_hat == pytest.approx(np.mean(accepted), abs=1e-12)
        trace.append((a, est.tau_hat))
    assert est.changes == 0
    # the fault the detector fixes: the step's first samples refused, the mean far off for long
    assert est.rejected >= 10
    assert max(th for a, th in trace if a < STEP_AT + STEP_FOR) < 0.2
    assert min(th for a, th in trace if a > STEP_AT + STEP_FOR + 3.0) > 0.09   # > 30 ms off, 3 s later


@pytest.mark.parametrize("n_bad", [1, 2, 5])
def test_a_few_outliers_never_move_it(n_bad):
    base = list(_jittery(200, seed=7, mean=0.060, spread=0.005))
    for at in (50, 120):
        base[at:at] = [0.45] * n_bad            # a burst of n_bad held loop-backs
    on, _ = _track({}, [(0.0, x) for x in base])
    off, _ = _track({"change_detection": False}, [(0.0, x) for x in base])
    assert on.changes == 0 and on.tau_hat == off.tau_hat and 0.055 < on.tau_hat < 0.065
    assert on.rejected_by["outlier"] == 2 * n_bad


def test_a_change_restarts_the_mean_and_the_outlier_history():
    est = make_delay_estimator({"change_samples": 6})
    for x in _jittery(100, seed=8, mean=0.060, spread=0.003):
        est.update(x)
    new = list(_jittery(6, seed=9, mean=0.200, spread=0.003))
    for x in new[:5]:
        est.update(x)
        assert est.changes == 0 and est.last_reason == "outlier"
    est.update(new[5])
    assert est.changes == 1 and est.last_reason is None
    assert est.tau_hat == pytest.approx(np.median(new), abs=1e-12)
    assert est.last_change[0] == pytest.approx(0.060, abs=0.002)
    # eq. 5 goes on from there as if those six were its samples so far
    est.update(0.21)
    assert est.tau_hat == pytest.approx(np.median(new) + (0.21 - np.median(new)) / 7, abs=1e-12)
    assert est.status()["changes"] == 1
