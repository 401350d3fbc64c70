"""The MPC node's logic: reference alignment, input checks, what is sent and when."""
import math

import numpy as np
import pytest

from paced5g_control.contract import MpcResult
from paced5g_control.mpc_core import MpcCore, ReferenceInput, StateInput, sample_reference
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig
from paced5g_control.trajectory import make_shape, sample_horizon
from paced5g_msgs.modes import MODE_HOVER, MODE_OPTIMAL, MODE_SHIFTED, MODE_UNCOMPENSATED

MODEL = ModelParams()
NMPC = NmpcConfig(horizon=20)
SHAPE = make_shape({"shape": "fast_circle"})
TS = NMPC.Ts


def reference(stamp, n=36):
    return ReferenceInput(stamp, TS, *sample_horizon(SHAPE, stamp, TS, n))


def state(made_at, tau=0.07, t_m=None, d_up=0.03, x=None, active=True, predictor="rollout"):
    t_m = made_at - d_up if t_m is None else t_m
    x = np.r_[SHAPE(t_m + tau)[0], SHAPE(t_m + tau)[1], 0.0, 0.0] if x is None else x
    return StateInput(np.asarray(x, float), tau, t_m, t_m + d_up, made_at, active, predictor)


def core(**kw):
    return MpcCore(MpcConfig.from_dict(kw), NMPC, MODEL)


def optimal(u, n=NMPC.horizon):
    return MpcResult(True, np.asarray(u, float), "test", "ok",
                     u_plan=np.tile(u, (n, 1)) + np.linspace(0, 0.01, n)[:, None], predicted_positions=np.zeros((n + 1, 3)))


def test_hermite_resampling_matches_the_shape():
    ref = reference(10.0)
    for t0 in (0.0, 0.0137, 0.3, 0.52):
        P, V, A, n_ext, n_clamp = sample_reference(ref, t0, TS, 21, 0.5)
        assert n_ext == 0 and n_clamp == 0
        for j in (0, 5, 20):
            p, v, a = SHAPE(10.0 + t0 + j * TS)
            np.testing.assert_allclose(P[j], p, atol=1e-7)
            np.testing.assert_allclose(V[j], v, atol=1e-5)
            np.testing.assert_allclose(A[j], a, atol=2e-3)


def test_extrapolation_is_counted_and_bounded():
    ref = reference(0.0, n=10)                      # 11 points: 0.333 s
    P, V, A, n_ext, n_clamp = sample_reference(ref, 0.2, TS, 21, 0.2)
    t = 0.2 + TS * np.arange(21)
    end = 10 * TS
    assert n_ext == int(np.sum((t > end + TS) & (t <= end + 0.2)))
    assert n_clamp == int(np.sum(t > end + 0.2)) > 0
    # constant-acceleration extrapolation stays close to the circle for a short time
    k = int(np.argmax(t > end + 0.05))
    np.testing.assert_allclose(P[k], SHAPE(t[k])[0], atol=1e-3)
    # held (zero velocity) beyond the allowed extrapolation
    np.testing.assert_allclose(P[-1], P[-2])
    assert np.all(V[-1] == 0)


def test_state_time_uses_the_measured_uplink_when_the_clocks_agree():
    c = core()
    st = state(5.0, tau=0.07, d_up=0.03)
    assert c.state_time(st) == pytest.approx(st.measurement_stamp + 0.07)
    skewed = st._replace(measurement_stamp=st.measurement_stamp - 100.0)   # a drone clock 100 s off
    assert c.state_time(skewed) == pytest.approx(st.measurement_received + 0.07)
    assert c.counters["clock_unsynced"] == 1
    assert core(uplink_delay=0.01).state_time(skewed) == pytest.approx(st.measurement_received + 0.06)


def test_request_carries_the_reference_aligned_with_the_state():
    c = core()
    assert c.on_reference(reference(5.0))
    assert c.on_state(state(5.02, tau=0.08))
    req, info = c.prepare(5.03)
    t_x = 5.02 - 0.03 + 0.08
    assert info["reference_offset"] == pytest.approx(t_x - 5.0)
    assert req.ref_pos.shape == (NMPC.horizon + 1, 3)
    for j in (0, 7, 20):
        np.testing.assert_allclose(req.ref_pos[j], SHAPE(t_x + j * TS)[0], atol=1e-7)
    assert req.compensated and not req.obstacle_active and req.seq == 1


def test_nothing_is_sent_before_a_state_and_a_first_optimal_command():
    c = core()
    req, info = c.prepare(0.0)
    assert req is None and not info["send"] and c.counters["no_state"] == 1
    c.on_state(state(0.1))
    req, info = c.prepare(0.1)
    assert req is None and not info["send"] and c.counters["no_reference"] == 1
    c.on_reference(reference(0.1))
    req, info = c.prepare(0.12)
    assert req is not None
    u, mode, seq = c.finish(None, "optimizer_timeout")      # the optimizer is not ready yet
    assert u is None and c.counters["not_started"] == 1 and c.counters["optimizer_timeout"] == 1
    u, mode, seq = c.finish(optimal(MODEL.hover_input() + [0.01, 0.02, 0.0]))
    assert mode == MODE_OPTIMAL and seq == 1


def test_stale_state_and_failed_calls_fall_back_shifted_then_hover():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    c.prepare(1.0)
    u0 = MODEL.hover_input() + [0.02, 0.05, -0.05]
    res = optimal(u0)
    c.finish(res)
    seqs = []
    for k in range(1, NMPC.horizon):
        req, info = c.prepare(1.0 + 0.3 + k * TS)           # no new state: stale
        assert req is None and info["send"] and info["reason"] == "state_stale"
        u, mode, seq = c.finish(None)
        assert mode == MODE_SHIFTED
        np.testing.assert_allclose(u, res.u_plan[k])
        seqs.append(seq)
    u, mode, seq = c.finish(None, "optimizer_failure")
    assert mode == MODE_HOVER and np.all(np.isfinite(u))
    assert abs(u[1] - c.u_prev[1]) <= NMPC.dphi_max
    assert seqs == list(range(2, NMPC.horizon + 1)) and seq == NMPC.horizon + 1
    assert c.counters["state_stale"] == NMPC.horizon - 1 and c.counters["optimizer_failure"] == 1


def test_optimizer_answer_is_clipped_and_a_non_finite_one_replaced():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    c.finish(optimal(MODEL.hover_input()))
    u, mode, _ = c.finish(optimal([5.0, 1.0, -1.0]))       # far outside: clipped, rate-limited
    assert mode == MODE_OPTIMAL
    np.testing.assert_allclose(u, [NMPC.thrust_max, NMPC.dphi_max, -NMPC.dtheta_max])
    bad = optimal([math.nan, 0.0, 0.0])
    u, mode, _ = c.finish(bad)
    assert mode == MODE_SHIFTED and np.all(np.isfinite(u)) and c.counters["optimizer_failure"] == 1


def test_an_unsolved_answer_takes_the_one_fallback_like_a_missing_one():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    c.prepare(1.0)
    assert c.finish(MpcResult(False, reason="solver_failure"))[0] is None     # not started: nothing sent
    first = optimal(MODEL.hover_input() + [0.02, 0.05, -0.05])
    c.finish(first)
    for k in (1, 2):
        u, mode, _ = c.finish(MpcResult(False, reason="solver_failure") if k == 1 else None, "optimizer_timeout")
        assert mode == MODE_SHIFTED
        np.testing.assert_allclose(u, first.u_plan[k])
        assert len(c.predicted) == NMPC.horizon + 1 - k
    assert c.counters["optimizer_unsolved"] == 1 and c.counters["optimizer_timeout"] == 2
    assert c.counters["mode_shifted"] == 2


def test_a_solved_answer_on_a_raw_state_is_marked_uncompensated():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0, tau=0.0, predictor="none"))
    req, _ = c.prepare(1.0)
    assert not req.compensated
    _, mode, _ = c.finish(optimal(MODEL.hover_input()))
    assert mode == MODE_UNCOMPENSATED and c.counters["mode_uncompensated"] == 1


@pytest.mark.parametrize("bad,counter", [
    (dict(x=np.full(8, np.nan)), "state_invalid"),
    (dict(tau=-0.1), "state_invalid"),
    (dict(active=False), "state_inactive"),
])
def test_invalid_states_are_dropped_and_counted(bad, counter):
    c = core()
    assert c.on_state(state(1.0))
    st = state(1.01)._replace(**bad)
    assert not c.on_state(st) and c.counters[counter] == 1
    assert c.state.made_at == 1.0


def test_out_of_order_inputs_are_dropped():
    c = core()
    assert c.on_state(state(2.0)) and not c.on_state(state(1.0))
    assert c.counters["state_out_of_order"] == 1
    assert c.on_reference(reference(2.0)) and not c.on_reference(reference(1.5))
    assert c.counters["reference_out_of_order"] == 1
    bad = reference(3.0)._replace(positions=np.full((37, 3), np.nan))
    assert not c.on_reference(bad) and c.counters["reference_invalid"] == 1


def test_obstacle_inactive_stale_or_valid():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    ob = StateInput(np.array([1.0, 0.0, 0.8, -1.0, 0.0, 2.0]), 0.07, 0.97, 1.0, 1.0, True, "ballistic")
    assert c.on_obstacle(ob)
    req, _ = c.prepare(1.01)
    assert req.obstacle_active and np.allclose(req.obstacle_vel, [-1, 0, 2])
    req, _ = c.prepare(1.0 + 0.26)
    assert req is None                                       # (the UAV state is stale as well)
    c.on_state(state(1.3))
    req, _ = c.prepare(1.31)
    assert not req.obstacle_active and c.counters["obstacle_stale"] == 1
    assert c.on_obstacle(ob._replace(made_at=1.3, active=False))
    req, _ = c.prepare(1.31)
    assert not req.obstacle_active and c.counters["obstacle_absent"] == 1
    assert not c.on_obstacle(ob._replace(made_at=1.35, x=np.full(6, np.nan)))
    assert c.counters["obstacle_invalid"] == 1


def test_deadline_accounting():
    c = core()                                               # the period is nmpc.Ts = 1/30 s
    assert not c.end_step(0.0, 0.02)
    assert c.end_step(0.0, 0.04) and c.counters["deadline_missed"] == 1


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError, match=r"mpc: unknown parameter\(s\) ratee"):
        MpcConfig.from_dict({"ratee": 30})
