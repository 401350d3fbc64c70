"""The cheaper 100 Hz / 30 Hz code of issue #16 computes what the code it replaced computed.

Each fast path (the rollout on floats, the observer's written-out position update, the medians
in plain Python, the whole-horizon shape sampling) is compared with the straightforward numpy
form it replaced, on random inputs; and the state estimator's obstacle cadence is checked
against what the mpc core then knows about the obstacle."""
import math

import numpy as np
import pytest

from paced5g_control import disturbance_observer as dob
from paced5g_control.clock_offset import ClockOffsetEstimator, median
from paced5g_control.estimation_core import Prediction, StateEstimatorCore
from paced5g_control.model import integrate
from paced5g_control.mpc_core import MpcCore, state_input
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig, TrajectoryConfig
from paced5g_control.predictor import RolloutPredictor
from paced5g_control.reference_clock import ReferenceClock
from paced5g_control.trajectory import make_shape, sample_shape

P = ModelParams()


def _numpy_rollout(x, tau, inputs, d, max_step=0.02):
    """The rollout as it was: model.integrate through the inputs, the last one extended."""
    seq = inputs or [(P.hover_input(d), 0.0)]
    remaining = tau
    for i, (u, span) in enumerate(seq):
        if remaining <= 0.0:
            break
        step = remaining if i == len(seq) - 1 else min(span, remaining)
        x = integrate(x, u, P, step, max_step, d)
        remaining -= step
    return x


def test_the_float_rollout_is_the_numpy_rk4():
    rng = np.random.default_rng(4)
    pred = RolloutPredictor(P)
    for _ in range(200):
        x = rng.normal(0, 0.5, 8)
        inputs = [(P.hover_input() + rng.normal(0, [0.03, 0.2, 0.2]), rng.uniform(0, 0.05))
                  for _ in range(rng.integers(0, 7))]
        tau, d = rng.uniform(0, 0.4), rng.normal(0, 1.0, 3)
        np.testing.assert_allclose(pred.predict(x, tau, inputs, d), _numpy_rollout(x, tau, inputs, d),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(pred.predict(x, tau, inputs), _numpy_rollout(x, tau, inputs, None),
                                   rtol=0, atol=1e-12)


def _matrix_step(x, P, tr, a, z, r, q, freeze):
    """One predict + position update in matrix form: F P F^T + Q, K = P H^T / s (d's row zeroed
    when frozen), the Joseph form."""
    e1, e2, ec = tr
    F = np.array([[1.0, e1, e2], [0.0, ec, e1], [0.0, 0.0, 1.0]])
    xp = F @ np.array(x) + np.array([e2, e1, 0.0]) * a
    Pp = F @ np.array(P) @ F.T + np.diag([0.0, q[0], q[1]])
    H = np.array([[1.0, 0.0, 0.0]])
    k = Pp @ H.T / (Pp[0, 0] + r)
    if freeze:
        k[2] = 0.0
    A = np.eye(3) - k @ H
    return xp + k[:, 0] * (z - xp[0]), A @ Pp @ A.T + r * (k @ k.T)


@pytest.mark.parametrize("freeze", [False, True])
def test_the_written_out_position_step_is_the_matrix_kalman_step(freeze):
    rng = np.random.default_rng(5)
    for _ in range(200):
        L = rng.normal(0, 1, (3, 3))
        P_ = (L @ L.T + 0.1 * np.eye(3)).tolist()
        x, z, r = rng.normal(0, 1, 3).tolist(), float(rng.normal()), float(rng.uniform(1e-6, 1.0))
        dt, c = float(rng.uniform(1e-3, 0.05)), float(rng.uniform(0.05, 0.5))
        tr, a, q = dob._transition(c, dt), float(rng.normal()), (float(rng.uniform(0, 0.1)), float(rng.uniform(0, 0.1)))
        xn, Pn, gated = dob._axis_step(x, P_, tr, a, (z,), [r], q, freeze, 0.0)
        x_ref, P_ref = _matrix_step(x, P_, tr, a, z, r, q, freeze)
        assert not gated
        np.testing.assert_allclose(xn, x_ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(Pn, P_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(np.array(Pn), np.array(Pn).T)
    # beyond the gate: dropped, the old state returned
    x0, P0 = [0.0, 0.0, 0.0], [[1e-6, 0, 0], [0, 1, 0], [0, 0, 1]]
    assert dob._axis_step(x0, P0, dob._transition(0.1, 0.01), 0.0, (1.0,), [1e-6], (0.0, 0.0), freeze, 64.0) \
        == (x0, P0, True)


def test_median_is_numpys():
    rng = np.random.default_rng(6)
    for n in (1, 2, 3, 10, 51, 300):
        v = rng.normal(0, 1, n).tolist()
        assert median(v) == float(np.median(v))


def test_the_clock_offset_takes_the_fastest_round_trips_as_before():
    """Mostly slow round trips: fewer than MIN_CANDIDATES within the margin of the fastest, so the
    five fastest (ties by arrival) give the median; then many fast ones: all within the margin."""
    rng = np.random.default_rng(7)
    c = ClockOffsetEstimator(10.0, 0.01)
    rtts, offs = [], []
    for k in range(60):
        rtt = 0.02 if k % 17 == 0 else float(rng.uniform(0.05, 0.3))
        t1 = k / 30.0
        off = 0.2 + float(rng.normal(0, 0.002))
        c.add(t1, off + t1 + rtt / 2, t1 + rtt)
        rtts.append(rtt)
        offs.append(c._offsets[-1])
        r, o = np.array(rtts), np.array(offs)
        if len(r) >= 3:
            order = np.argsort(r, kind="stable")
            n = max(int(np.count_nonzero(r <= r[order[0]] + 0.01)), min(5, len(order)))
            assert c.offset == float(np.median(o[order[:n]]))


def _obstacle(t, active):
    """A ball thrown at t = 1 s (in free fall from then), inactive before and after 1.3 s."""
    dt = max(0.0, t - 1.0)
    return OdometrySample(t, np.array([1.0 - 2.0 * dt, 0.0, 1.0 + 3.0 * dt - 4.905 * dt * dt]),
                          np.array([-2.0, 0.0, 3.0 - 9.81 * dt]), 0.0, 0.0, 0.0, active)


def _first(preds, t):
    """The mpc's single obstacle from a PredictedObstacles list: the active one, else absent."""
    act = [o.state for o in preds if o.state.active]
    return act[0] if act else Prediction(False, np.zeros(6), 0.0, t, t, "kalman", 0)


def test_an_absent_obstacle_is_sent_on_change_and_every_keepalive_and_the_mpc_knows_it():
    """100 Hz obstacle odometry, inactive for 1 s, a ball in flight for 0.3 s, inactive again; a
    UAV prediction every 10 ms. Published: every one while the track lives (the ball's first
    sample tentative, then active), its end once, and with no track the first at once, then one
    per obstacle_keepalive (0.1 s). Fed to the mpc core, its obstacle is the right one at every
    step: never stale, active exactly while the track is confirmed."""
    core = StateEstimatorCore(P, {"delay": {"prior": 0.05}, "obstacles": {"stamp_noise": 0.0}})   # exact stamps
    mpc = MpcCore(MpcConfig(), NmpcConfig(), P)
    sent, known = [], []
    for k in range(200):
        t = k * 0.01
        active = 1.0 <= t < 1.3
        core.on_obstacle_odometry(_obstacle(t, active), t)
        out = core.obstacles_to_publish(t)
        if out is not None:
            sent.append((t, [o.track for o in out], any(o.state.active for o in out)))
            mpc.on_obstacle(state_input(_first(out, t), t), t)
        ob = mpc.obstacle
        known.append((1.005 < t < 1.3, ob is not None and ob.active, ob is not None and t - ob.made_at > 0.25))
    # the keep-alive: the first odometry at least 0.1 s after the last one sent (10 ms apart)
    times = [t for t, tracks, _ in sent if not tracks and t < 1.0]
    assert times[0] == 0.0 and all(0.1 - 1e-9 <= g <= 0.11 + 1e-9 for g in np.diff(times))
    flight = [(tracks, a) for t, tracks, a in sent if 1.0 <= t < 1.3]
    assert flight == [(["tentative"], False)] + [(["confirmed"], True)] * 29   # tau 50 ms: the 2nd is enough
    assert [tracks for t, tracks, _ in sent if t >= 1.3][0] == ["ended"]       # the end, at once
    after = [t for t, tracks, _ in sent if t >= 1.3]                          # then "none" kept alive
    assert after[0] == pytest.approx(1.3) and all(not tr for t, tr, _ in sent if t > 1.3)
    assert all(0.1 - 1e-9 <= g <= 0.11 + 1e-9 for g in np.diff(after))
    assert 10 + 30 + 7 >= len(sent) >= 9 + 30 + 6
    assert core.counters["obstacle_unchanged"] == 200 - len(sent)
    assert all(a == b for a, b, _ in known)           # the mpc's obstacle is active exactly when it is
    assert not any(stale for _, _, stale in known)    # and never older than its obstacle_max_age
    # no odometry at all: "none" is absent too, sent once then kept alive
    fresh = StateEstimatorCore(P)
    assert [fresh.obstacles_to_publish(t) is not None for t in (0.0, 0.05, 0.1, 0.12)] == [True, False, True, False]
    # a clock that steps back does not silence it
    assert fresh.obstacles_to_publish(0.0) is not None


SHAPES = [{"shape": "circle"}, {"shape": "fast_circle", "hold": 4.0}, {"shape": "figure_eight", "hold": 1.0},
          {"shape": "hover"}, {"shape": "waypoints"}, {"shape": "waypoints", "loop": True, "hold": 2.0}]


@pytest.mark.parametrize("cfg", SHAPES)
def test_sampling_a_whole_horizon_is_sampling_each_point(cfg):
    shape = make_shape(TrajectoryConfig.from_dict(cfg))
    t = np.linspace(-1.0, 40.0, 1001)
    P_, V, A = sample_shape(shape, t)
    want = np.array([np.concatenate(shape(float(ti))) for ti in t])
    assert np.abs(np.hstack([P_, V, A]) - want).max() <= 1e-12
    # any callable still works, point by point
    P2, _, _ = sample_shape(lambda s: shape(0.0), t[:3])
    np.testing.assert_allclose(P2, np.tile(shape(0.0)[0], (3, 1)))


@pytest.mark.parametrize("cfg", SHAPES[1:4])
def test_the_reference_clock_horizon_is_its_point_by_point_composite(cfg):
    """Through a start rejoin, two pauses and their rejoins and ramps: every point of every
    horizon equals ReferenceClock._at (the definition)."""
    ck = ReferenceClock(TrajectoryConfig.from_dict(cfg), None, 0.0)
    ck.on_odometry(0.0, (0.3, 1.2, 0.5))
    ck.start(0.0)
    dt, n = 1.0 / 30, 75
    phases = set()
    for k in range(750):
        t = k * dt
        if not (10 < t < 12 or 20 < t < 21):
            ck.on_loopback(t)
        ck.on_odometry(t, (0.1, 0.9, 0.7))
        ck.tick(t)
        phases.add(ck.phase)
        got = np.hstack(ck.sample_horizon(t, dt, n))
        want = np.array([np.concatenate(ck._at(t, i * dt)[:3]) for i in range(n + 1)])
        assert np.abs(got - want).max() <= 1e-12
    assert phases == {"run", "rejoin", "paused"} and ck.counters["rejoins"] == 2
    assert ck.counters["start_rejoins"] == 1


def test_no_nan_reaches_a_refilled_message():
    """A sanity check of the float paths: an absurd but finite state predicts finitely."""
    x = np.array([0.0, 0.0, 1.0, 19.0, -19.0, 5.0, 1.2, -1.2])
    out = RolloutPredictor(P).predict(x, 0.5, [(P.hover_input() * 2, 0.5)], [3.0, -3.0, 3.0])
    assert all(math.isfinite(v) for v in out)
