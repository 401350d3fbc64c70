"""The MPC node's logic: reference alignment, input checks, what is sent and when."""
import math

import numpy as np
import pytest

from paced5g_control.contract import MpcResult
from paced5g_control.mpc_core import MpcCore, ReferenceInput, Resync, StateInput, sample_reference, state_input
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig
from paced5g_control.trajectory import make_shape, sample_horizon
from paced5g_msgs.modes import (
    HEALTH_BLIND,
    HEALTH_DEGRADED,
    HEALTH_OPTIMAL,
    MODE_HOVER,
    MODE_OPTIMAL,
    MODE_SHIFTED,
    MODE_UNCOMPENSATED,
)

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
    assert req.compensated and req.obstacles is None and req.seq == 1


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
    u, mode, seq, health = c.finish(None, "optimizer_timeout")      # the optimizer is not ready yet
    assert u is None and health is None and c.counters["not_started"] == 1 and c.counters["optimizer_timeout"] == 1
    u, mode, seq, health = c.finish(optimal(MODEL.hover_input() + [0.01, 0.02, 0.0]))
    assert mode == MODE_OPTIMAL and seq == 1 and health == HEALTH_OPTIMAL and c.plan_age == 0.0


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
        u, mode, seq, health = c.finish(None)
        assert mode == MODE_SHIFTED and health == HEALTH_BLIND     # a stale state: blind, however young the plan
        np.testing.assert_allclose(u, res.u_plan[k])
        seqs.append(seq)
    u, mode, seq, _ = c.finish(None, "optimizer_failure")
    assert mode == MODE_HOVER and np.all(np.isfinite(u))
    assert abs(u[1] - c.u_prev[1]) <= NMPC.dphi_max
    assert seqs == list(range(2, NMPC.horizon + 1)) and seq == NMPC.horizon + 1
    assert c.counters["state_stale"] == NMPC.horizon - 1 and c.counters["optimizer_failure"] == 1


def test_optimizer_answer_is_clipped_and_a_non_finite_one_replaced():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    c.finish(optimal(MODEL.hover_input()))
    u, mode, _, _ = c.finish(optimal([5.0, 1.0, -1.0]))       # far outside: clipped, rate-limited
    assert mode == MODE_OPTIMAL
    np.testing.assert_allclose(u, [NMPC.thrust_max, NMPC.dphi_max, -NMPC.dtheta_max])
    bad = optimal([math.nan, 0.0, 0.0])
    u, mode, _, _ = c.finish(bad)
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
        u, mode, _, _ = c.finish(MpcResult(False, reason="solver_failure") if k == 1 else None, "optimizer_timeout")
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
    _, mode, _, health = c.finish(optimal(MODEL.hover_input()))
    assert mode == MODE_UNCOMPENSATED and c.counters["mode_uncompensated"] == 1 and health == HEALTH_OPTIMAL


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
    assert req.obstacles.shape == (1, 7) and np.allclose(req.obstacles[0, 3:6], [-1, 0, 2])
    assert req.obstacles[0, 6] == 0.0                        # a single-obstacle input carries no uncertainty
    req, _ = c.prepare(1.0 + 0.26)
    assert req is None                                       # (the UAV state is stale as well)
    c.on_state(state(1.3))
    req, _ = c.prepare(1.31)
    assert req.obstacles is None and c.counters["obstacle_stale"] == 1
    assert c.on_obstacle(ob._replace(made_at=1.3, active=False))
    req, _ = c.prepare(1.31)
    assert req.obstacles is None and c.counters["obstacle_absent"] == 1
    assert not c.on_obstacle(ob._replace(made_at=1.35, x=np.full(6, np.nan)))
    assert c.counters["obstacle_invalid"] == 1


def test_deadline_accounting():
    c = core()                                               # the period is nmpc.Ts = 1/30 s
    assert not c.end_step(0.0, 0.02)
    assert c.end_step(0.0, 0.04) and c.counters["deadline_missed"] == 1


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError, match=r"mpc: unknown parameter\(s\) ratee"):
        MpcConfig.from_dict({"ratee": 30})


# --- health --------------------------------------------------------------------------------------
def _flown_with_a_dead_optimizer(c, t0, seconds):
    """Solve once at t0, then the optimizer fails at every step on fresh states: the outputs."""
    c.on_reference(reference(t0, n=200))
    c.on_state(state(t0))
    c.prepare(t0)
    first = c.finish(optimal(MODEL.hover_input() + [0.02, 0.05, -0.05]))
    outs = []
    for k in range(1, int(round(seconds / TS)) + 1):
        t = t0 + k * TS
        assert c.on_state(state(t), t)
        req, _ = c.prepare(t)
        assert req is not None
        outs.append((t, c.finish(None, "optimizer_failure"), c.plan_age))
    return first, outs


def test_health_follows_the_plan_age_and_blind_commands_are_still_sent():
    c = core(blind_after=0.41)                      # 12 steps (0.40 s) degraded, the 13th (0.43 s) blind
    first, outs = _flown_with_a_dead_optimizer(c, 1.0, 2.0)
    assert first.health == HEALTH_OPTIMAL and c.counters["health_optimal"] == 1
    healths = [o.health for _, o, _ in outs]
    assert healths == [HEALTH_DEGRADED] * 12 + [HEALTH_BLIND] * (len(outs) - 12)
    assert [o.mode for _, o, _ in outs[:NMPC.horizon - 1]] == [MODE_SHIFTED] * (NMPC.horizon - 1)
    assert {o.mode for _, o, _ in outs[NMPC.horizon - 1:]} == {MODE_HOVER}
    for t, o, age in outs:
        assert age == pytest.approx(t - 1.0)
        assert o.u is not None and np.all(np.isfinite(o.u))     # sent, every one (seq +1)
    assert [o.seq for _, o, _ in outs] == list(range(2, len(outs) + 2))
    assert c.counters["health_degraded"] == 12 and c.counters["health_blind"] == len(outs) - 12
    assert c.counters["sent"] == len(outs) + 1


def test_no_fallback_is_flyable_beyond_blind_after_without_a_fresh_solved_plan():
    """What the onboard arbiter flies (OPTIMAL, DEGRADED) from a dead optimizer's fallback chain:
    never a hover command, never one from a plan older than blind_after."""
    for blind_after in (0.1, 0.5, 5.0):
        c = core(blind_after=blind_after)
        _, outs = _flown_with_a_dead_optimizer(c, 3.0, 3.0)
        flown = [(o, age) for _, o, age in outs if o.health != HEALTH_BLIND]
        assert all(o.mode == MODE_SHIFTED and age <= blind_after for o, age in flown)
        assert flown, "the young shifted plan is flyable"
        assert outs[-1][1].health == HEALTH_BLIND


def test_a_solved_answer_without_a_fresh_state_of_this_step_is_blind():
    c = core()
    c.on_reference(reference(1.0))
    c.on_state(state(1.0))
    assert c.finish(optimal(MODEL.hover_input())).health == HEALTH_BLIND    # no step opened (prepare)
    req, info = c.prepare(1.0 + 0.3)                                        # stale state
    assert req is None and info["reason"] == "state_stale"
    assert c.finish(None).health == HEALTH_BLIND


# --- input times: future stamps and no lock-out -----------------------------------------------------
def test_a_reference_from_the_future_is_refused_and_locks_nothing_out():
    c = core()
    assert c.on_reference(reference(10.0), 10.01)
    assert not c.on_reference(reference(110.0), 10.02)                 # 100 s ahead of its arrival
    assert c.counters["reference_future"] == 1
    assert c.on_reference(reference(10.0 + 0.4), 10.03)                # due within the tolerance: kept
    for k in range(1, 20):
        assert c.on_reference(reference(10.4 + k * TS), 10.4 + k * TS)
    assert c.counters["reference_out_of_order"] == 0 and c.reference.stamp == pytest.approx(10.4 + 19 * TS)


def test_a_reference_lockout_ends_after_resync_after():
    warnings = []
    c = MpcCore(MpcConfig(resync_after=0.21), NMPC, MODEL, warn=warnings.append)
    assert c.on_reference(reference(110.0))                            # no arrival time: not checked
    kept = [c.on_reference(reference(10.0 + k * TS), 10.0 + k * TS) for k in range(10)]
    assert kept == [False] * 7 + [True] * 3                            # refused for 0.233 s >= 0.21 s
    assert c.counters["reference_out_of_order"] == 7 and c.counters["reference_resync"] == 1
    assert c.reference.stamp == pytest.approx(10.0 + 9 * TS) and len(warnings) == 1


def test_isolated_replays_never_resynchronise():
    c = core()
    assert c.on_reference(reference(10.0), 10.0)
    for k in range(1, 6):                       # an old reference once a second: refused every time
        assert not c.on_reference(reference(9.0), 10.0 + k)
    assert c.counters["reference_out_of_order"] == 5 and c.counters["reference_resync"] == 0
    assert c.reference.stamp == 10.0


def test_a_state_from_the_future_is_refused_or_resynchronised():
    c = core(resync_after=0.215)
    assert c.on_state(state(1.0), 1.001)
    fake = state(101.0)                                  # made and measured 100 s ahead
    assert not c.on_state(fake, 1.01) and c.counters["state_future"] == 1
    assert c.on_state(state(1.02), 1.021)
    c2 = core(resync_after=0.215)                         # taken without an arrival check ...
    assert c2.on_state(fake)
    c2.on_reference(reference(1.0))
    req, info = c2.prepare(1.03)                         # ... it is not fresh: made in the future
    assert req is None and info["reason"] == "state_stale"
    kept = [c2.on_state(state(1.03 + k / 100.0), 1.03 + k / 100.0) for k in range(30)]
    assert kept.index(True) == 22 and all(kept[22:])     # 0.22 s of refusals, then the genuine stream
    assert c2.counters["state_out_of_order"] == 22 and c2.counters["state_resync"] == 1


def test_an_obstacle_from_the_future_is_refused_or_resynchronised():
    c = core(resync_after=0.215)
    ob = StateInput(np.array([1.0, 0.0, 0.8, -1.0, 0.0, 2.0]), 0.07, 0.97, 1.0, 1.0, True, "ballistic")
    assert not c.on_obstacle(ob._replace(made_at=101.0), 1.0) and c.counters["obstacle_future"] == 1
    assert c.on_obstacle(ob._replace(made_at=101.0))                   # no arrival time: kept ...
    kept = [c.on_obstacle(ob._replace(made_at=1.0 + k / 100.0), 1.0 + k / 100.0) for k in range(30)]
    assert kept.index(True) == 22 and c.counters["obstacle_resync"] == 1   # ... until the resync


def test_resync_needs_a_continuous_streak():
    r = Resync(0.2)
    assert not any(r.refused(t) for t in (0.0, 0.1, 0.19))
    assert r.refused(0.2)
    r.accepted()
    assert not r.refused(1.0) and not r.refused(1.3) and not r.refused(1.45)   # 1.3: a gap, new streak
    assert r.refused(1.55)


# --- the onboard clock offset --------------------------------------------------------------------------
def _aligned(offset, synced, d_up=0.03):
    """(reference_offset, ref_pos) of a step whose state's odometry was stamped on a clock ``offset``
    ahead of the edge's (onboard = edge + offset), the estimator's estimate of it given or not."""
    c = core()
    c.on_reference(reference(5.0))
    t_m = 5.02 - d_up                                   # edge time of the measurement
    st = state(5.02, tau=0.08, d_up=d_up)
    st = st._replace(measurement_stamp=t_m + offset, clock_offset=offset if synced else 0.0, clock_synced=synced)
    assert c.on_state(st, 5.021)
    req, info = c.prepare(5.03)
    return info["reference_offset"], req.ref_pos, c.counters


@pytest.mark.parametrize("offset", [0.2, -0.5, -0.2, 0.0])
def test_a_synced_clock_offset_gives_the_alignment_of_agreeing_clocks(offset):
    ref_offset0, pos0, _ = _aligned(0.0, False)
    assert ref_offset0 == pytest.approx(5.02 - 0.03 + 0.08 - 5.0)
    got, pos, counters = _aligned(offset, True)
    assert got == pytest.approx(ref_offset0, abs=1e-9)
    np.testing.assert_allclose(pos, pos0, atol=1e-9)
    assert counters["clock_offset_used"] == 1 and counters["clock_unsynced"] == 0
    assert counters["uplink_delay_implausible"] == 0


def test_an_unsynced_offset_is_what_misaligned_the_reference():
    ref_offset0, _, _ = _aligned(0.0, False)
    got, _, counters = _aligned(-0.2, False)        # onboard 0.2 s behind: d_up reads 0.23 s, plausible
    assert got == pytest.approx(ref_offset0 - 0.2) and counters["clock_unsynced"] == 0


def test_an_implausible_uplink_delay_is_clamped_and_counted():
    c = core()
    st = state(5.02, tau=0.08)._replace(clock_offset=0.7, clock_synced=True)   # a wrong offset: d_up 0.73 s
    assert c.state_time(st) == pytest.approx(st.measurement_received + 0.08 - c.cfg.max_clock_offset)
    st = st._replace(clock_offset=-0.3)                                         # d_up -0.27 s
    assert c.state_time(st) == pytest.approx(st.measurement_received + 0.08)
    assert c.counters["uplink_delay_implausible"] == 2 and c.counters["clock_offset_used"] == 2
    assert core(uplink_delay=0.01).state_time(st) == pytest.approx(st.measurement_received + 0.07)  # fixed wins


def test_state_input_takes_the_offset_from_a_prediction_that_has_one():
    import collections

    old = collections.namedtuple("Old", "active x tau measurement_stamp measurement_received predictor "
                                        "last_cmd_seq disturbance disturbance_state")
    p = old(True, np.zeros(8), 0.1, 1.0, 1.02, "rollout", 3, np.zeros(3), "active")
    st = state_input(p, 1.03)
    assert st.clock_offset == 0.0 and st.clock_synced is False and st.made_at == 1.03
    new = collections.namedtuple("New", old._fields + ("clock_offset", "clock_offset_error", "clock_synced"))
    st = state_input(new(*p, -0.2, 0.004, True), 1.03)
    assert st.clock_offset == -0.2 and st.clock_synced is True
    assert not core().on_state(st._replace(clock_offset=math.nan)), "a NaN offset is an invalid state"


# --- late answers (#16): the plan the next step shifts from ------------------------------------------
def _planned(base, n=NMPC.horizon):
    """A solved answer whose plan's inputs are numbered: input j has thrust base + 0.001 j (inside
    the rate bounds from one to the next, so the clipping never hides which one was taken)."""
    u_plan = np.tile(np.asarray(base, float), (n, 1))
    u_plan[:, 0] += 0.001 * np.arange(n)
    return MpcResult(True, u_plan[0].copy(), "test", "ok", u_plan=u_plan, predicted_positions=np.zeros((n + 1, 3)))


def _stepping(c, t0):
    """A core that solved its first step at t0 with plan A (thrust base 0.30); returns A and a
    function running step k (stamp t0 + k Ts, a fresh state) with a given answer and failure."""
    c.on_reference(reference(t0, n=200))
    c.on_state(state(t0))
    c.prepare(t0)
    a = _planned([0.30, 0.0, 0.0])
    assert c.finish(a).mode == MODE_OPTIMAL

    def step(k, result=None, failure="optimizer_timeout", late=None):
        t = t0 + k * TS
        assert c.on_state(state(t), t)
        req, info = c.prepare(t)
        assert req is not None
        if late is not None:                          # the late answer noticed at this step's start
            c.late_answer(*late)
        return c.finish(result, failure), info["tag"]
    return a, step


def test_a_late_answer_is_the_plan_the_next_step_shifts_from():
    c = core()
    a, step = _stepping(c, 1.0)
    out1, tag1 = step(1, None, "optimizer_timeout")      # step 1's call times out: A shifted by one
    assert out1.mode == MODE_SHIFTED and out1.u[0] == pytest.approx(0.301)
    assert tag1 == (2, pytest.approx(1.0 + TS))           # step numbers count from 1 (step 0 was number 1)
    b = _planned([0.31, 0.0, 0.0])                         # step 1's answer, 28 ms late
    out2, _ = step(2, None, "optimizer_timeout", late=(b, tag1))   # step 2 times out too
    assert out2.mode == MODE_SHIFTED and out2.health == HEALTH_DEGRADED
    assert out2.u[0] == pytest.approx(0.311), "B's input 1 (one step after its own), not A's input 2 (0.302)"
    assert c.plan_age == pytest.approx(TS), "the plan is as old as the step it was solved for"
    assert c.cause == "optimizer_timeout"
    out3, _ = step(3, None, "optimizer_busy")
    assert out3.u[0] == pytest.approx(0.312) and out3.health == HEALTH_DEGRADED
    assert c.plan_age == pytest.approx(2 * TS) and c.cause == "optimizer_busy"
    assert c.counters["late_answer_adopted"] == 1 and c.counters["late_answer_used"] == 2
    assert c.counters["optimizer_timeout"] == 2 and c.counters["optimizer_busy"] == 1


def test_a_late_answer_noticed_steps_later_is_shifted_by_the_steps_since_its_own():
    c = core()
    a, step = _stepping(c, 1.0)
    _, tag1 = step(1, None, "optimizer_timeout")
    out2, _ = step(2, None, "optimizer_busy")            # still running at step 2: busy, A's input 2
    assert out2.u[0] == pytest.approx(0.302)
    out3, _ = step(3, None, "optimizer_timeout", late=(_planned([0.31, 0.0, 0.0]), tag1))   # noticed at step 3
    assert out3.u[0] == pytest.approx(0.312), "B's input 2: two steps after step 1"
    assert c.plan_age == pytest.approx(2 * TS) and out3.health == HEALTH_DEGRADED


def test_a_late_answer_older_than_the_plan_held_or_unsolved_is_not_taken():
    c = core()
    a, step = _stepping(c, 1.0)
    _, tag1 = step(1, None, "optimizer_timeout")
    out2, _ = step(2, _planned([0.32, 0.0, 0.0]), "")    # step 2 solved in time: plan C
    assert out2.mode == MODE_OPTIMAL and out2.u[0] == pytest.approx(0.32)
    assert not c.late_answer(_planned([0.31, 0.0, 0.0]), tag1)   # step 1's answer arrives after: older
    out3, _ = step(3, None, "optimizer_timeout")
    assert out3.u[0] == pytest.approx(0.321), "still C's input 1"
    _, tag4 = step(4, None, "optimizer_timeout")
    assert not c.late_answer(MpcResult(False, reason="solver_failure", status="3"), tag4)
    nan = _planned([0.31, 0.0, 0.0])
    nan.u_plan[3, 1] = math.nan
    assert not c.late_answer(nan, tag4)
    out5, _ = step(5, None, "optimizer_busy")
    assert out5.u[0] == pytest.approx(0.323), "C's input 3 (three steps after its own)"
    assert c.counters["late_answer_superseded"] == 1 and c.counters["late_answer_unusable"] == 2
    assert c.counters["late_answer_adopted"] == c.counters["late_answer_used"] == 0


def test_a_late_plan_follows_the_health_rule_of_any_plan():
    c = core(blind_after=0.09)                          # ages of 1 and 2 steps are flyable, 3 (0.1 s) not
    a, step = _stepping(c, 1.0)
    _, tag1 = step(1, None, "optimizer_timeout")
    healths = [step(2, None, "optimizer_timeout", late=(_planned([0.31, 0.0, 0.0]), tag1))[0].health]
    healths += [step(k, None, "optimizer_busy")[0].health for k in (3, 4, 5)]
    assert healths == [HEALTH_DEGRADED, HEALTH_DEGRADED, HEALTH_BLIND, HEALTH_BLIND]   # ages 1, 2, 3, 4 Ts
    assert c.plan_age == pytest.approx(4 * TS)


@pytest.mark.parametrize("case, cause", [("timeout", "optimizer_timeout"), ("busy", "optimizer_busy"),
                                         ("failure", "optimizer_failure"), ("unsolved", "optimizer_unsolved"),
                                         ("stale", "state_stale"), ("no_reference", "no_reference"),
                                         ("solved", "")])
def test_every_step_not_solved_names_its_cause(case, cause):
    c = core()
    a, step = _stepping(c, 1.0)
    if case in ("timeout", "busy", "failure"):
        step(1, None, cause)
    elif case == "unsolved":
        step(1, MpcResult(False, reason="solver_failure"), "")
    elif case == "solved":
        step(1, _planned([0.31, 0.0, 0.0]), "")
    elif case == "stale":
        assert c.prepare(1.0 + 0.3)[0] is None
        c.finish(None)
    else:
        c.reference = None
        assert c.prepare(1.0 + TS)[0] is None
        c.finish(None)
    assert c.cause == cause
