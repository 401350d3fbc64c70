"""The onboard clock offset from loop-backs (clock_offset.py): NTP midpoint, fastest-RTT median."""
import math

import numpy as np
import pytest

from paced5g_control.clock_offset import MIN_SAMPLES, ClockOffsetEstimator

TS = 1.0 / 30


def loopbacks(n, offset, d_down=0.035, d_up=0.030, jitter=0.005, seed=1, t0=0.0, step_at=None, step=0.0):
    """(t1, t2, t4) of n commands sent every TS: onboard clock = edge clock + offset (+ step from
    edge time step_at on), each leg d + |N(0, jitter)|."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t1 = t0 + k * TS
        t_rx = t1 + d_down + abs(rng.normal(0, jitter))         # edge time the drone receives it
        off = offset + (step if step_at is not None and t_rx >= step_at else 0.0)
        out.append((t1, t_rx + off, t_rx + d_up + abs(rng.normal(0, jitter))))
    return out


def feed(est, samples):
    for s in samples:
        est.add(*s)
    return est


def test_offset_is_the_midpoint_biased_by_half_the_leg_difference():
    est = feed(ClockOffsetEstimator(), loopbacks(300, -0.2))   # the drone's clock 0.2 s behind
    assert est.synced
    # t2 - (t1 + t4)/2 = offset + (d_down - d_up)/2: the down leg is 5 ms longer here (a solve)
    assert est.offset == pytest.approx(-0.2 + 0.0025, abs=0.002)
    # the error is half the fastest round trip, and the true offset lies within it
    assert est.error == pytest.approx(0.5 * (0.035 + 0.030), abs=0.002)
    assert abs(est.offset - (-0.2)) <= est.error


def test_unsynced_until_enough_stamped_samples():
    est = ClockOffsetEstimator()
    samples = loopbacks(MIN_SAMPLES, 0.3)
    for t1, _t2, t4 in samples:
        assert est.add(t1, 0.0, t4) == "no_onboard_stamp"   # not provided: skipped
    assert not est.synced and est.offset == 0.0 and est.rejected_by["no_onboard_stamp"] == MIN_SAMPLES
    for s in samples[:-1]:
        est.add(*s)
    assert not est.synced
    est.add(*samples[-1])
    assert est.synced and est.offset == pytest.approx(0.3, abs=0.01)


def test_a_single_bogus_onboard_stamp_does_not_move_it():
    samples = loopbacks(300, 0.05)
    clean = feed(ClockOffsetEstimator(), samples).offset
    for i in (2, 150, 299):                   # at start-up, mid-window, as the newest
        bad = list(samples)
        t1, t2, t4 = bad[i]
        bad[i] = (t1, t2 + 100.0, t4)         # a stamp 100 s off, with a normal round trip
        est = ClockOffsetEstimator()
        for k, s in enumerate(bad):
            est.add(*s)
            if k >= MIN_SAMPLES:
                assert abs(est.offset - 0.05) < 0.01, (i, k)
        assert est.offset == pytest.approx(clean, abs=1e-3)
    # even the fastest round trip of the window carrying a bogus stamp: two of them
    bad = list(samples)
    for i in (100, 101):
        t1, t2, t4 = bad[i]
        bad[i] = (t1, t2 - 100.0, t1 + 0.001)
    est = feed(ClockOffsetEstimator(), bad)
    assert est.offset == pytest.approx(0.05, abs=0.01)


def test_a_step_of_the_onboard_clock_is_followed_after_about_half_a_window():
    window = 10.0
    est = ClockOffsetEstimator(window=window)
    samples = loopbacks(int(30 / TS), 0.1, step_at=15.0, step=0.25)
    followed = None
    for t1, t2, t4 in samples:
        est.add(t1, t2, t4)
        if t4 > 15.0 and followed is None and abs(est.offset - 0.35) < 0.01:
            followed = t4 - 15.0
        if t4 < 15.0 and t4 > 1.0:
            assert abs(est.offset - 0.1) < 0.01
    assert followed is not None and 0.3 * window < followed < 0.7 * window
    assert est.offset == pytest.approx(0.35, abs=0.01)
    assert est.changes == 1 and est.last_change[0] == pytest.approx(0.1, abs=0.01)


def test_restart_forgets_and_resyncs_from_new_samples():
    est = feed(ClockOffsetEstimator(), loopbacks(60, 0.1))
    est.restart()
    assert not est.synced and est.restarts == 1
    feed(est, loopbacks(MIN_SAMPLES, 0.4, t0=2.0))
    assert est.synced and est.offset == pytest.approx(0.4, abs=0.01) and est.changes == 1


def test_the_window_slides_and_a_thin_window_keeps_the_estimate():
    est = feed(ClockOffsetEstimator(window=2.0), loopbacks(90, 0.1))   # 3 s of samples
    assert len(est._window) <= int(2.0 / TS) + 1
    est.add(20.0, 20.05 + 0.3, 20.1)       # one sample after a long gap (and another offset)
    assert est.synced and est.offset == pytest.approx(0.1, abs=0.01)   # kept: one sample is no median


def test_absurd_samples_are_refused_and_counted():
    est = ClockOffsetEstimator()
    assert est.add(1.0, math.nan, 1.1) == "non_finite"
    assert est.add(1.0, 5.0, math.inf) == "non_finite"
    assert est.add(1.2, 5.0, 1.1) == "negative_rtt"       # arrived before it was sent
    assert est.samples == 0 and est.status()["skipped_negative_rtt"] == 1
    with pytest.raises(ValueError):
        ClockOffsetEstimator(window=0.0)
