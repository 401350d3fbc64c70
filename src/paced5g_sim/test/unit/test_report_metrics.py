"""Report metrics on arrays (no ROS): interpolation, RMS, windows, throws, recovery, link.json."""
import math

import numpy as np
import pytest

from paced5g_sim.report import timeseries as M
from paced5g_sim.report.link import link_delays

T0 = 1.7e9  # absolute stamps like a wall clock: float64 keeps ~0.2 us here


def test_interp_is_linear_inside_and_nan_outside_unsorted_input():
    t = T0 + np.array([2.0, 0.0, 1.0, 1.0])
    v = np.array([[2.0, 20.0], [0.0, 0.0], [1.0, 10.0], [1.0, 10.0]])
    out = M.interp(T0 + np.array([-0.1, 0.25, 1.5, 2.0, 2.1]), t, v)
    np.testing.assert_allclose(out[1:4], [[0.25, 2.5], [1.5, 15.0], [2.0, 20.0]], atol=1e-6)
    assert np.isnan(out[0]).all() and np.isnan(out[4]).all()


def test_rms_of_constant_offset_and_mean_distance():
    e = np.tile([0.03, -0.04, 0.0], (50, 1))
    r = M.rms_xyz(e)
    assert r["x"] == pytest.approx(0.03) and r["y"] == pytest.approx(0.04) and r["z"] == 0.0
    assert r["euc"] == pytest.approx(0.05) and r["mean_euc"] == pytest.approx(0.05) and r["n"] == 50
    # a sign-alternating error: RMS and mean distance both 0.05, mean of the error itself 0
    e[::2] *= -1
    assert M.rms_xyz(e)["euc"] == pytest.approx(0.05)
    assert M.rms_xyz(np.zeros((0, 3))) is None


def test_euclidean_rms_exceeds_mean_distance_for_varying_error():
    e = np.zeros((4, 3))
    e[:, 0] = [0.0, 0.0, 0.0, 0.04]
    r = M.rms_xyz(e)
    assert r["euc"] == pytest.approx(0.02) and r["mean_euc"] == pytest.approx(0.01)


def test_tracking_error_uses_window_and_reference_span():
    t_ref = T0 + np.arange(0, 10.0, 1 / 30)
    p_ref = np.column_stack([0.5 * (t_ref - T0), np.ones_like(t_ref), 0.8 * np.ones_like(t_ref)])
    t_act = T0 + np.arange(-1.0, 12.0, 0.01)
    p_act = np.column_stack([0.5 * (t_act - T0), 1.02 * np.ones_like(t_act), 0.8 * np.ones_like(t_act)])
    t, e = M.tracking_error(t_act, p_act, t_ref, p_ref, (T0 + 2.0, None))
    assert t.min() >= T0 + 2.0 and t.max() <= t_ref[-1]
    np.testing.assert_allclose(e, np.tile([0.0, 0.02, 0.0], (len(t), 1)), atol=1e-6)


def test_estimation_error_compares_at_measurement_plus_tau():
    t_true = T0 + np.arange(0, 5.0, 0.002)
    p_true = np.column_stack([np.sin(t_true - T0), np.zeros_like(t_true), np.zeros_like(t_true)])
    t_meas = T0 + np.arange(1.0, 4.0, 0.01)
    tau = np.full_like(t_meas, 0.067)
    p_pred = np.column_stack([np.sin(t_meas - T0 + 0.067), np.zeros_like(t_meas), np.zeros_like(t_meas)])
    active = np.ones(len(t_meas), dtype=bool)
    active[:10] = False
    t, e = M.estimation_error(t_meas, tau, p_pred, t_true, p_true, active)
    assert len(t) == len(t_meas) - 10
    assert np.abs(e).max() < 1e-6  # exact up to the truth's interpolation
    # the same predictions compared at the measurement time instead would be off by ~v * tau
    _, e0 = M.estimation_error(t_meas, 0 * tau, p_pred, t_true, p_true, active)
    assert M.rms_xyz(e0)["x"] > 0.03


def test_hold_end_and_first_within():
    t = T0 + np.arange(0, 6.0, 0.1)
    x = np.where(t - T0 <= 2.0, 0.0, 0.5 * (t - T0 - 2.0))
    p = np.column_stack([x, np.ones_like(x), 0.8 * np.ones_like(x)])
    assert M.hold_end(t, p) == pytest.approx(T0 + 2.0, abs=1e-6)
    assert M.hold_end(t, np.tile([0, 1, 0.8], (len(t), 1))) is None
    d = np.maximum(1.0 - 0.25 * (t - T0), 0.0)
    assert M.first_within(t, d, 0.1) == pytest.approx(T0 + 3.7, abs=1e-6)
    assert M.first_within(t, d + 1, 0.1) is None


def test_intervals_bridge_a_dropped_sample_and_split_two_throws():
    t = T0 + np.arange(0, 10.0, 0.01)
    flag = ((t - T0 >= 2.0) & (t - T0 <= 3.0)) | ((t - T0 >= 6.0) & (t - T0 <= 6.5))
    flag[250] = False  # one glitched sample inside the first throw
    spans = M.intervals(t, flag)
    assert len(spans) == 2
    assert spans[0][0] == pytest.approx(T0 + 2.0, abs=1e-6) and spans[0][1] == pytest.approx(T0 + 3.0, abs=1e-6)
    assert spans[1][0] == pytest.approx(T0 + 6.0, abs=1e-6)
    assert M.intervals(t, np.zeros_like(t)) == []


def test_closest_approach_and_distance_series():
    t = T0 + np.arange(0, 2.0, 0.01)
    p_uav = np.zeros((len(t), 3))
    p_ball = np.column_stack([t - T0 - 1.0, np.full_like(t, 0.3), np.zeros_like(t)])
    td, d = M.distance_series(t, p_uav, t, p_ball)
    dmin, tmin = M.closest_approach(td, d, (T0, T0 + 2.0))
    assert dmin == pytest.approx(0.3) and tmin == pytest.approx(T0 + 1.0, abs=1e-6)
    assert M.closest_approach(td, d, (T0 + 5, T0 + 6)) == (None, None)


def test_recovery_after_known_decay():
    t = T0 + np.arange(0, 10.0, 0.005)
    err = 0.02 + 0.3 * np.exp(-np.maximum(t - T0 - 1.0, 0) / 0.5) * (t - T0 >= 1.0)
    expect = 0.5 * math.log(0.3 / 0.08)
    assert M.recovery_after(t, err, T0 + 1.0) == pytest.approx(expect, abs=0.006)
    assert M.recovery_after(t, np.full_like(t, 0.02), T0 + 1.0) == 0.0
    assert M.recovery_after(t, np.full_like(t, 0.5), T0 + 1.0) is None
    # a stop before the error is back: not recovered
    assert M.recovery_after(t, err, T0 + 1.0, t_stop=T0 + 1.3) is None
    assert M.recovery_after(t, err, T0 + 20.0) is None


def test_rate_and_percentiles():
    t = T0 + np.arange(0, 10.0, 1 / 30)
    r = M.rate(t)
    assert r["mean"] == pytest.approx(30.0, rel=1e-6) and r["bin_min"] in (29.0, 30.0) and r["bin_max"] in (30.0, 31.0)
    gappy = np.delete(t, np.arange(100, 110))
    assert M.rate(gappy)["max_gap"] == pytest.approx(11 / 30, abs=1e-6)
    assert M.rate(t[:1]) is None
    p = M.percentiles(np.arange(101.0), (50, 99))
    assert p["p50"] == 50.0 and p["p99"] == 99.0 and p["max"] == 100.0
    assert M.percentiles([]) is None


def test_moving_average():
    np.testing.assert_allclose(M.moving_average([1, 2, 3, 4], 2), [1.0, 1.5, 2.5, 3.5])


@pytest.mark.parametrize("doc", [
    {"profile": "default", "down": {"delay_mean": 0.030}, "up": {"delay_mean": 0.032}},
    {"directions": [{"direction": "up", "delay_mean_ms": 32.0}, {"direction": "down", "delay_mean_ms": 30.0}],
     "profile": "default"},
    {"stats": {"down": {"profile": "default", "delay_mean": 0.030}, "up": {"delay_mean": 0.032}}},
])
def test_link_json_shapes(doc):
    d = link_delays(doc)
    assert d["profile"] == "default"
    assert d["down"] == pytest.approx(0.030) and d["up"] == pytest.approx(0.032)
    assert d["closed_loop"] == pytest.approx(0.062)


def test_link_json_override_and_garbage():
    assert link_delays({"closed_loop_mean": 0.07, "down": {"delay_mean": 0.01}})["closed_loop"] == 0.07
    assert link_delays(None)["closed_loop"] is None
    assert link_delays({"down": {"delay_mean": 0.01}})["closed_loop"] is None
