"""The obstacle tracker under hostile input (review REV, session 6): stamps out of order inside a
gated run, non-finite samples, child frames that alias a ball, sources cycling ids, a clock that
steps back, and mocap stamps with jitter. Each of these broke the first version."""
import math
import random

import numpy as np
import pytest

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.obstacle_tracker import ObstacleTracker, obstacle_id
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams

G = 9.81
DT = 0.01


def _truth(p0, v0, t):
    return [p0[0] + v0[0] * t, p0[1] + v0[1] * t, p0[2] + v0[2] * t - 0.5 * G * t * t]


def _tracked(n=5):
    """A tracker whose ball 0 has ``n`` exact samples of a throw (t = 0 .. (n - 1) DT)."""
    tr = ObstacleTracker()
    for k in range(n):
        assert tr.update(0, k * DT, _truth((0, 0, 1), (0, 3, 3), k * DT), k * DT) in ("started", "accepted")
    return tr


def _positive_definite(track):
    return all(a > 0 and c > 0 and a * c - b * b > 0 for a, b, c in track.P)


def test_a_gated_run_with_a_duplicate_stamp_neither_crashes_nor_loses_the_track():
    """Reachable from the estimator: a source clock stepping back ~0.21 s while samples are gated
    makes the stamp gate resync onto a stamp equal to a gated one (was: ZeroDivisionError in the
    bounce test)."""
    tr = _tracked()
    far = (1.0, 1.0, 2.0)                  # nowhere near the prediction: gated
    assert [tr.update(0, s, far, s) for s in (0.05, 0.06, 0.06)] == ["gated", "gated", "gated"]
    assert tr.counters["gated_out_of_order"] == 2
    track, = tr.tracks()
    assert track.state != "ended" and track.samples == 5 and _positive_definite(track)


def test_a_gated_run_out_of_time_order_keeps_the_covariance_positive_definite():
    """A future-stamped sample opens a gated run, two more in the past of it complete it: the
    restart used to propagate through a negative step (velocity variance -0.002 m^2/s^2, then a
    math domain error on the next sample)."""
    tr = _tracked()
    assert [tr.update(0, s, (0.0, 0.15, 1.1), s) for s in (0.5, 0.05, 0.06)] == ["gated"] * 3
    track, = tr.tracks()
    assert _positive_definite(track), track.P
    for k in range(7, 12):
        s = k * DT
        tr.update(0, s, _truth((0, 0, 1), (0, 3, 3), s), s)
        track, = tr.tracks()
        assert _positive_definite(track), track.P
    p, v, sp, _ = track.predict(0.1)
    assert math.dist(p, _truth((0, 0, 1), (0, 3, 3), 0.21)) < 0.01 and sp < 0.01


@pytest.mark.parametrize("bad", [(float("nan"), (0.0, 0.15, 1.1)), (0.05, (0.0, float("inf"), 1.1)),
                                 (0.05, (float("nan"), 0.15, 1.1))])
def test_non_finite_samples_are_counted_and_never_reach_the_state(bad):
    tr = _tracked()
    stamp, z = bad
    assert tr.update(0, stamp, z, 0.05) == "non_finite"
    for k in range(5, 10):
        tr.update(0, k * DT, _truth((0, 0, 1), (0, 3, 3), k * DT), k * DT)
    track, = tr.tracks()
    p, v, sp, sv = track.predict(0.1)
    assert all(math.isfinite(c) for c in p + v + [sp, sv]) and track.samples == 10
    assert tr.counters["non_finite"] == 1
    assert ObstacleTracker().update(3, float("nan"), (0, 0, 1), 0.0) == "non_finite"   # no track either


@pytest.mark.parametrize("frame", ["obstacle_\u0661", "obstacle_007", "obstacle_01", "obstacle_1\n", "obstacle_ 1",
                                   "obstacle_-1", "obstacle_9999999", "obstacle_99999999999", "Obstacle_1"])
def test_child_frames_that_would_alias_a_ball_are_not_balls(frame):
    assert obstacle_id(frame) is None


def test_valid_child_frames():
    assert [obstacle_id(f) for f in ("obstacle", "", "obstacle_0", "obstacle_10", "obstacle_999999")] == \
        [0, 0, 0, 10, 999999]


def test_a_source_cycling_ids_without_predictions_cannot_grow_the_tracks():
    """No UAV odometry, so nothing prunes: each id seen once then marked inactive used to stay."""
    tr = ObstacleTracker()
    for i in range(2000):
        assert tr.update(i, 1.0, (0.0, 0.0, 1.0), 1.0) == "started"
        tr.update(i, 1.01, (0.0, 0.0, 1.0), 1.01, active=False)
    assert len(tr.tracks()) <= 2 * tr.cfg.max_tracks
    assert tr.counters["ended_unreported"] >= 2000 - 2 * tr.cfg.max_tracks


def _ball(t, t0=5.0, stamp_shift=0.0, active=True):
    p = _truth((1.0, 0.0, 1.0), (-2.0, 0.0, 3.0), t - t0)
    return OdometrySample(t + stamp_shift, np.array(p), np.zeros(3), 0, 0, 0, active)


def test_a_source_clock_stepping_back_restarts_the_track_when_the_gate_resyncs():
    """The stamp gate takes the stepped-back clock as its new baseline after resync_after (0.2 s);
    the track on the old clock then took every sample as out of order until it went stale."""
    core = StateEstimatorCore(ModelParams(), {"delay": {"prior": 0.05}})
    t = 5.0
    while t < 5.1:
        core.on_obstacle_odometry(_ball(t), t)
        t = round(t + DT, 6)
    while t < 5.4:                              # the source's stamps now 2 s behind
        core.on_obstacle_odometry(_ball(t, stamp_shift=-2.0), t)
        core.predict_obstacles(t)
        t = round(t + DT, 6)
    o, = core.predict_obstacles(t)
    assert core.tracker.counters["forgotten_resync"] == 1
    assert o.track == "confirmed" and o.state.active and o.samples >= 5       # on the new clock
    assert o.state.measurement_stamp == pytest.approx(t - DT - 2.0)
    assert math.dist(o.state.x[:3], _truth((1.0, 0.0, 1.0), (-2.0, 0.0, 3.0), t - DT - 5.0 + o.state.tau)) < 0.01


def _jittered_throws(tracker_cfg, n=40, jitter=0.0005, seed=11):
    """Errors [m] of every active prediction (tau U(70, 150) ms) of ``n`` throws whose stamps carry
    a bridge's receipt jitter (Gaussian, clipped at 3 std, as the sim's mocap: 0.5 ms)."""
    rng = random.Random(seed)
    errs = []
    for _ in range(n):
        tr = ObstacleTracker(tracker_cfg)
        p0 = (rng.uniform(-3, -2), rng.uniform(-1, 1), rng.uniform(0.5, 1.5))
        v0 = (rng.uniform(3, 8), rng.uniform(-1, 1), rng.uniform(1, 4))
        for k in range(100):
            t = k * DT
            z = [c + rng.gauss(0.0, 0.0003) for c in _truth(p0, v0, t)]
            stamp = t + max(-3 * jitter, min(3 * jitter, rng.gauss(0.0, jitter)))
            if tr.update(0, stamp, z, t).startswith("ended"):
                break
            for track in tr.tracks():
                tau = rng.uniform(0.07, 0.15)
                p, _, sp, _ = track.predict(tau)
                if tr.active(track, p, sp):
                    errs.append(math.dist(p, _truth(p0, v0, track.stamp + tau)))
            tr.prune()
    return errs


def test_stamp_jitter_is_part_of_the_measurement_model():
    """A bridge stamps at receipt: 0.5 ms of jitter on an 8 m/s ball is 4 mm of position error,
    8x measurement_noise. Without it in the model the filter is sure of a velocity it does not
    know (issue #17: no active obstacle off by more than 5 cm)."""
    naive = _jittered_throws({"stamp_noise": 0.0})
    assert max(naive) > 0.05                    # the stream is hard enough to show it
    errs = _jittered_throws({"stamp_noise": 0.0005})
    assert len(errs) > 0.8 * len(naive) and max(errs) < 0.05, max(errs)


def test_pending_warnings_are_bounded_when_nobody_pops_them():
    """The ROS-free closed loop (EdgeController) never calls pop_warnings: a ball whose stamps keep
    jumping (a resync warning each time) must not grow the core's memory."""
    core = StateEstimatorCore(ModelParams())
    t, shift = 5.0, 0.0
    for _ in range(400):
        for _ in range(25):                       # 0.25 s of samples, then the clock jumps 1 s
            core.on_obstacle_odometry(OdometrySample(t + shift, np.array([0.0, 0.0, 1.0]), np.zeros(3), 0, 0, 0, True), t)
            t = round(t + DT, 6)
        shift += 1.0
    assert core.counters["obstacle_odom_resync"] >= 300
    warnings = core.pop_warnings()
    assert 0 < len(warnings) <= 64 and all(kind == "obstacle_resync" for kind, _ in warnings)
    assert core.pop_warnings() == []
