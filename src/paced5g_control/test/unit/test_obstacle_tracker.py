"""The ballistic obstacle filter and its tracks (obstacle_tracker), alone and in the estimator core,
on simulated throws with the simulator's mocap noise (paced5g_sim mocap.py / crazyflie.yaml:
0.3 mm per axis at 100 Hz, positions only)."""
import math
import random

import numpy as np
import pytest

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.obstacle_tracker import ObstacleTracker, obstacle_id
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams

G = 9.81
NOISE = 0.0003      # the sim's mocap position noise [m]
EXACT = {"stamp_noise": 0.0}   # these streams are stamped at capture (no bridge jitter): the model says so
DT = 0.01           # the sim's mocap period [s]


def _free_fall(p0, v0, t, drag=0.0):
    """The true ball ``t`` after launch at p0, v0 (closed form; with drag, :func:`_drag_path`)."""
    if drag == 0.0:
        return [p0[0] + v0[0] * t, p0[1] + v0[1] * t, p0[2] + v0[2] * t - 0.5 * G * t * t]
    path = _drag_path(tuple(p0), tuple(v0), drag)
    i = min(int(t / 0.001), len(path) - 2)
    w = t / 0.001 - i
    return [a + w * (b - a) for a, b in zip(path[i], path[i + 1])]


_PATHS = {}


def _drag_path(p0, v0, drag, duration=1.5, h=0.001):
    """Positions every ``h`` of a ball with quadratic drag (RK4 on floats), computed once per throw."""
    key = (p0, v0, drag)
    if key not in _PATHS:
        def acc(v):
            k = drag * math.sqrt(sum(c * c for c in v))
            return [-k * v[0], -k * v[1], -G - k * v[2]]

        p, v, out = list(p0), list(v0), [list(p0)]
        for _ in range(int(duration / h) + 1):
            k1 = acc(v)
            k2 = acc([v[i] + 0.5 * h * k1[i] for i in range(3)])
            k3 = acc([v[i] + 0.5 * h * k2[i] for i in range(3)])
            k4 = acc([v[i] + h * k3[i] for i in range(3)])
            p = [p[i] + h * (v[i] + h / 6 * (k1[i] + k2[i] + k3[i])) for i in range(3)]
            v = [v[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3)]
            out.append(p)
        _PATHS[key] = out
    return _PATHS[key]


def _throws(n, seed):
    """``n`` throws of 3-8 m/s from 2-3 m away, as bench_throws aims them at a drone near 0.8 m."""
    rng = random.Random(seed)
    for _ in range(n):
        yield ([rng.uniform(-3, -2), rng.uniform(-1, 1), rng.uniform(0.5, 1.5)],
               [rng.uniform(3, 8), rng.uniform(-1, 1), rng.uniform(1, 4)], rng)


def _fly(tracker, p0, v0, rng, taus=(0.07, 0.15), drag=0.0, steps=150, oid=0):
    """Feed one throw at 100 Hz with mocap noise; after each sample predict tau ~ U(taus) ahead.
    Returns [(sample index from 1, error [m], position_sigma, active)]."""
    out = []
    for k in range(steps):
        t = k * DT
        z = [c + rng.gauss(0.0, NOISE) for c in _free_fall(p0, v0, t, drag)]
        if tracker.update(oid, t, z, t).startswith("ended"):
            break
        tau = rng.uniform(*taus)
        for tr in tracker.tracks():
            p, _, sp, _ = tr.predict(tau)
            out.append((tr.samples, math.dist(p, _free_fall(p0, v0, t + tau, drag)), sp, tracker.active(tr, p, sp)))
        tracker.prune()
    return out


def _p(values, q):
    return float(np.percentile(values, q))


def test_child_frame_ids():
    assert [obstacle_id(c) for c in ("obstacle", "obstacle_0", "obstacle_3", "", "obstacle_12")] == [0, 0, 3, 0, 12]
    assert [obstacle_id(c) for c in ("uav", "obstacle_", "obstacle_x", "obstacle_-1", "ball_1", None)] == [None] * 6


def test_prediction_error_from_the_third_sample_and_every_active_one_on_simulated_throws():
    """200 throws, tau 70-150 ms: from the 3rd sample on p95 <= 1 cm (issue #17's target); no
    prediction published active is off by more than 5 cm (measured max 1.8 cm, at the 2nd sample);
    the first sample (no velocity) is never active, and every throw is active by its 3rd sample."""
    rows = []
    for p0, v0, rng in _throws(200, seed=7):
        rows.append(_fly(ObstacleTracker(EXACT), p0, v0, rng))
    flat = [r for throw in rows for r in throw]
    late = [e for k, e, _, _ in flat if k >= 3]
    assert _p(late, 95) <= 0.01 and _p(late, 50) <= 0.003
    active = [e for _, e, _, a in flat if a]
    assert len(active) > 0.75 * len(flat) and max(active) <= 0.05   # not active: 1st samples, into the floor
    assert not any(a for k, _, _, a in flat if k == 1)
    first_active = [min(k for k, _, _, a in throw if a) for throw in rows]
    assert max(first_active) <= 3
    # the sigma is honest: the 3D error stays within 3 sigma (largest axis) in 99 % of predictions
    assert np.mean([e <= 3 * math.sqrt(3) * s for _, e, s, _ in flat if s < 1]) >= 0.99


def test_initialisation_velocity_from_the_first_samples():
    tr = ObstacleTracker(dict(EXACT, measurement_noise=NOISE))
    p0, v0 = [0.0, 0.0, 1.0], [4.0, -1.0, 2.0]
    tr.update(0, 0.0, _free_fall(p0, v0, 0.0), 0.0)
    track, = tr.tracks()
    assert track.samples == 1 and track.predict(0.0)[3] == pytest.approx(10.0)   # v unknown: its prior sigma
    tr.update(0, 0.01, _free_fall(p0, v0, 0.01), 0.01)
    p, v, sp, sv = track.predict(0.1)
    np.testing.assert_allclose(v, [4.0, -1.0, 2.0 - G * 0.11], atol=1e-3)     # two noise-free positions
    assert track.predict(0.0)[3] == pytest.approx(math.sqrt(2) * NOISE / 0.01, rel=0.05)  # two-point slope's sigma
    assert track.state == "tentative" and tr.active(track, p, sp) and track.state == "confirmed"


def test_an_outlier_is_gated_counted_and_does_not_move_the_state():
    tr = ObstacleTracker(EXACT)
    p0, v0, rng = [-2.0, 0.0, 1.0], [5.0, 0.0, 3.0], random.Random(3)
    errors = []
    for k in range(40):
        t = k * DT
        z = [c + rng.gauss(0.0, NOISE) for c in _free_fall(p0, v0, t)]
        if k == 20:
            z[1] += 0.08                             # a marker swap: 8 cm off
        status = tr.update(0, t, z, t)
        track, = tr.tracks()
        p, _, sp, _ = track.predict(0.1)
        errors.append(math.dist(p, _free_fall(p0, v0, track.stamp + 0.1)))
        if k == 20:
            assert status == "gated" and not tr.active(track, p, sp)   # inactive while it disagrees
        elif k > 2:
            assert status == "accepted" and tr.active(track, p, sp)
    assert tr.counters["gated"] == 1 and max(errors[3:]) < 0.01


def test_a_run_of_gated_samples_restarts_the_filter_from_them():
    """The ball is lost and another seen where it was not (a 30 cm jump, the same velocity): the
    run of gate_resync gated samples is not a bounce, so the filter restarts from it."""
    tr = ObstacleTracker()
    p0, v0 = [-2.0, 0.0, 1.0], [5.0, 0.0, 3.0]
    statuses = []
    for k in range(15):
        t = k * DT
        z = _free_fall(p0, v0, t)
        if k >= 8:
            z[1] += 0.3
        statuses.append(tr.update(0, t, z, t))
    assert statuses[8:11] == ["gated", "gated", "reinit"] and statuses[11:] == ["accepted"] * 4
    track, = tr.tracks()
    assert track.samples == 3 + 4 and tr.counters["reinit"] == 1
    p, _, sp, _ = track.predict(0.1)
    assert math.dist(p, np.add(_free_fall(p0, v0, 0.24), [0, 0.3, 0])) < 0.005 and tr.active(track, p, sp)


def test_floor_contact_ends_the_track_and_a_prediction_through_the_floor_is_inactive():
    tr = ObstacleTracker({"radius": 0.05})
    p0, v0 = [0.0, 0.0, 0.6], [1.0, 0.0, 0.0]        # falls 0.55 m to the floor in ~0.33 s
    statuses, at_floor = [], []
    for k in range(40):
        t = k * DT
        z = _free_fall(p0, v0, t)
        statuses.append(tr.update(0, t, z, t))
        for track in tr.tracks():
            p, _, sp, _ = track.predict(0.15)
            at_floor.append((track.state, tr.active(track, p, sp), p[2] < 0.05))
        tr.prune()
        if statuses[-1] == "ended_floor":
            end = k
            break
    assert _free_fall(p0, v0, end * DT)[2] < 0.05 <= _free_fall(p0, v0, (end - 1) * DT)[2]
    assert all(not active for state, active, low in at_floor if low)              # never active into the floor
    assert any(active for _, active, _ in at_floor) and at_floor[-1][0] == "ended"
    assert tr.tracks() == [] and tr.update(0, 0.5, [0.3, 0.0, 0.04], 0.5) == "ignored"   # rolling: no new track


def test_a_bounce_off_a_wall_ends_the_track_then_a_new_one_starts():
    tr = ObstacleTracker()
    p0, v0 = [-1.0, 0.0, 1.0], [6.0, 0.0, 2.0]
    t_hit = 1.0 / 6.0                                 # reaches the wall at x = 0
    statuses = []
    for k in range(40):
        t = k * DT
        p = _free_fall(p0, v0, t)
        if t > t_hit:                                 # mirrored by the wall, 80 % of the speed kept
            p[0] = -0.8 * (p[0] - 0.0)
        statuses.append(tr.update(0, t, p, t))
        tr.tracks()
        tr.prune()
    assert "ended_bounce" in statuses and tr.counters["ended_bounce"] == 1 and tr.counters["reinit"] == 0
    after = statuses[statuses.index("ended_bounce") + 1:]
    assert after[0] == "started" and after.count("accepted") >= 10 and "ended_bounce" not in after


def test_leaving_the_volume_and_the_source_going_inactive_end_the_track():
    tr = ObstacleTracker({"volume_min": [-5, -5, -1], "volume_max": [1.0, 5, 5]})
    statuses = [tr.update(0, k * DT, _free_fall([0.8, 0, 1.0], [6.0, 0, 0], k * DT), k * DT) for k in range(6)]
    assert statuses[:5] == ["started"] + ["accepted"] * 3 + ["ended_volume"] and statuses[5] == "ignored"
    assert [t.state for t in tr.tracks()] == ["ended"]
    tr.prune()
    tr.update(1, 0.0, [0, 0, 1.0], 0.0)
    assert tr.update(1, 0.01, [0, 0, 1.0], 0.01, active=False) == "ended_inactive"
    assert tr.update(2, 0.0, [0, 0, 1.0], 0.0, active=False) == "inactive" and tr.live() == 0


def test_max_tracks_drops_one_more_ball_counted():
    tr = ObstacleTracker({"max_tracks": 2})
    assert [tr.update(i, 0.0, [i, 0, 1.0], 0.0) for i in range(3)] == ["started", "started", "dropped_max_tracks"]
    assert tr.update(None, 0.0, [0, 0, 1.0], 0.0) == "dropped_id"
    assert tr.counters["dropped_max_tracks"] == 1 and tr.live() == 2
    tr.expire(1.0, 0.5)
    assert tr.counters["ended_stale"] == 2
    tr.prune()
    assert tr.update(2, 1.0, [2, 0, 1.0], 1.0) == "started"           # room again


def test_quadratic_drag_as_an_ekf():
    """A ball with drag (k = 0.1 1/m, a 5 m/s ball decelerates 2.5 m/s^2): the EKF with the drag
    predicts it to p95 <= 1 cm; the free-fall filter misses by several cm at 150 ms."""
    errs = {}
    for drag in (0.0, 0.1):
        rows = []
        for p0, v0, rng in _throws(30, seed=11):
            rows += _fly(ObstacleTracker({"drag": drag}), p0, v0, rng, taus=(0.15, 0.15), drag=0.1, steps=60)
        errs[drag] = _p([e for k, e, _, _ in rows if k >= 3], 95)
    assert errs[0.1] <= 0.01 and errs[0.0] > 2 * errs[0.1]


# --- in the estimator core: ids, two balls at once, cadence ---------------------------------------

P = ModelParams()


def _odom(t, p, active=True):
    return OdometrySample(t, np.array(p), np.zeros(3), 0.0, 0.0, 0.0, active)


def test_two_balls_at_once_on_one_stream_with_the_same_stamps():
    """Two balls from two sides, their odometry interleaved on obstacle/odometry with identical
    stamps (one mocap frame): each its own stream and track, both accurate."""
    core = StateEstimatorCore(P, {"delay": {"prior": 0.1}, "obstacles": EXACT})
    balls = {0: ([-2.0, 0.0, 0.8], [5.0, 0.0, 2.0]), 1: ([2.0, 0.5, 0.9], [-4.0, -1.0, 2.5])}
    rng = random.Random(5)
    errors = {0: [], 1: []}
    for k in range(30):
        t = k * DT
        for i, child in ((0, "obstacle_0"), (1, "obstacle_1")):
            z = [c + rng.gauss(0, NOISE) for c in _free_fall(*balls[i], t)]
            assert core.on_obstacle_odometry(_odom(t, z), t + 0.02, obstacle_id=obstacle_id(child))
        preds = core.predict_obstacles(t + 0.02)
        assert [o.id for o in preds] == [0, 1]
        for o in preds:
            if k >= 2:
                truth = _free_fall(*balls[o.id], o.state.measurement_stamp + o.state.tau)
                errors[o.id].append(math.dist(o.state.x[:3], truth))
                assert o.state.active and o.track == "confirmed" and o.samples == k + 1
    assert max(errors[0] + errors[1]) < 0.01
    assert core.counters["obstacle_odom_accepted"] == 60 and core.status()["obstacle_tracks"] == 2


def test_unknown_child_frames_and_invented_ids_are_counted_drops():
    core = StateEstimatorCore(P, {"obstacles": {"max_tracks": 2}})
    assert not core.on_obstacle_odometry(_odom(0.0, [0, 0, 1.0]), 0.0, obstacle_id=obstacle_id("uav"))
    assert core.counters["obstacle_odom_unknown_id"] == 1
    took = [core.on_obstacle_odometry(_odom(0.0, [0, 0, 1.0]), 0.0, obstacle_id=i) for i in range(20)]
    assert took[:2] == [True, True] and not any(took[2:])     # 2 tracks; the others' gates stay bounded
    assert core.status()["obstacle_track_dropped_max_tracks"] == 18
    assert len(core._gates) <= 1 + 4 * 2 and set(core._obstacle) == {0, 1}


def test_the_message_carries_every_track_and_reuses_its_entries():
    """PredictedObstacles from the core's list: ids, states, sigmas, tracks, header stamps passed
    through; serialised and read back equal; its entries refilled, not rebuilt, as the list changes."""
    rospy = pytest.importorskip("rospy")
    import io

    from paced5g_control.estimator_ros import fill_obstacles, obstacles_msg
    from paced5g_msgs.msg import PredictedObstacles

    core = StateEstimatorCore(P, {"delay": {"prior": 0.08}, "obstacles": EXACT})
    m = obstacles_msg()
    for k in range(3):
        for i, p0 in ((0, [-2.0, 0, 1.0]), (4, [2.0, 0, 1.2])):
            core.on_obstacle_odometry(_odom(k * DT, _free_fall(p0, [3.0, 0, 2.0], k * DT)), k * DT, obstacle_id=i)
    preds = core.predict_obstacles(0.025)
    stamps = {0: rospy.Time(7, 1), 4: rospy.Time(7, 2)}
    fill_obstacles(m, preds, rospy.Time(9, 5), lambda oid, _s: stamps[oid])
    first = m.obstacles[0]
    b = io.BytesIO()
    m.serialize(b)
    back = PredictedObstacles().deserialize(b.getvalue())
    assert [(o.id, o.track, o.samples, o.state.active) for o in back.obstacles] == [(0, "confirmed", 3, True),
                                                                                 (4, "confirmed", 3, True)]
    assert back.header.frame_id == "world" and back.header.stamp == rospy.Time(9, 5)
    assert [o.state.measurement_stamp for o in back.obstacles] == [stamps[0], stamps[4]]
    for o, pred in zip(back.obstacles, preds):
        assert o.state.position.x == pred.state.x[0] and o.state.velocity.z == pred.state.x[5]
        assert o.position_sigma == pred.position_sigma > 0 and o.velocity_sigma == pred.velocity_sigma > 0
        assert o.state.predictor == "kalman" and o.state.tau == pytest.approx(0.08 + 0.005)
    fill_obstacles(m, preds[:1], rospy.Time(9, 6), lambda oid, _s: stamps[oid])
    assert len(m.obstacles) == 1 and m.obstacles[0] is first
    fill_obstacles(m, [], rospy.Time(9, 7), lambda oid, _s: stamps[oid])
    assert m.obstacles == [] and m.header.stamp == rospy.Time(9, 7)


def _fly_jittered(tracker, p0, v0, rng, jitter=0.0005, tau=0.15, steps=150):
    """A bridge that stamps at receipt: the pose of capture time t carries stamp t + e, e ~ N(0,
    jitter) clipped at 3 std (paced5g_sim mocap stamp_jitter). Predictions are for stamp + tau and
    are judged against the ball there. Returns [(samples, error [m], active)]."""
    out = []
    for k in range(steps):
        t = k * DT
        stamp = t + max(-3 * jitter, min(3 * jitter, rng.gauss(0.0, jitter)))
        z = [c + rng.gauss(0.0, NOISE) for c in _free_fall(p0, v0, t)]
        if tracker.update(0, stamp, z, stamp).startswith("ended"):
            break
        for tr in tracker.tracks():
            p, _, sp, _ = tr.predict(tau)
            out.append((tr.samples, math.dist(p, _free_fall(p0, v0, tr.stamp + tau)), tracker.active(tr, p, sp)))
        tracker.prune()
    return out


@pytest.mark.parametrize("tau, p95_max", [(0.067, 0.01), (0.15, 0.015)])
def test_bridge_stamp_jitter_is_in_the_measurement_model_so_no_active_prediction_is_far_off(tau, p95_max):
    """0.5 ms of stamp jitter on a 3-8 m/s ball is 1.5-4 mm of position error, 5-13 x the mocap's
    noise. With the shipped stamp_noise (0.0005 s) and activation_sigma (2 cm) every active prediction
    stays within 5 cm (measured 3.4 / 4.2 cm at 67 / 150 ms) and the p95 from the 3rd sample is 0.67 cm
    at 67 ms, 1.17 cm at 150 ms (issue 17's 1 cm is missed there: the jitter, not the filter);
    activation waits for it (4th / 6th sample at the median). A model that trusts the stamps is
    active from the 2nd sample and 16-17 cm off."""
    shipped, exact = [], []
    for p0, v0, rng in _throws(100, seed=11):
        seed = rng.random()
        shipped.append(_fly_jittered(ObstacleTracker(), p0, v0, random.Random(seed), tau=tau))
        exact.append(_fly_jittered(ObstacleTracker(EXACT), p0, v0, random.Random(seed), tau=tau))
    rows = [r for throw in shipped for r in throw]
    late = [e for k, e, _ in rows if k >= 3]
    active = [e for _, e, a in rows if a]
    assert _p(late, 95) <= p95_max and max(active) <= 0.05
    assert all(any(a for _, _, a in throw) for throw in shipped)          # every throw becomes active
    assert max(min(k for k, _, a in throw if a) for throw in shipped) <= 15   # within 150 ms of its first pose
    exact_active = [e for throw in exact for _, e, a in throw if a]
    assert max(exact_active) > 0.05 > max(active)
