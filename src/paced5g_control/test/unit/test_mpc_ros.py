"""Message conversions of the mpc and optimizer nodes (need the generated messages, no master)."""
import math

import numpy as np
import pytest

pytest.importorskip("genpy")
pytest.importorskip("paced5g_msgs.srv")
pytest.importorskip("casadi")

from paced5g_control import mpc_ros  # noqa: E402
from paced5g_control.mpc_core import MpcCore, ReferenceInput, StateInput  # noqa: E402
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import NmpcOptimizer  # noqa: E402
from paced5g_control.trajectory import make_shape, sample_horizon  # noqa: E402
from paced5g_msgs.modes import HEALTH_BLIND, HEALTH_OPTIMAL  # noqa: E402

NMPC = NmpcConfig(horizon=10)
MODEL = ModelParams()


def _wire(msg):
    """Serialise and parse like a TCPROS round trip."""
    import io

    buf = io.BytesIO()
    msg.serialize(buf)
    back = type(msg)()
    back.deserialize(buf.getvalue())
    return back


def test_request_and_response_survive_the_wire():
    shape = make_shape({"shape": "fast_circle"})
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    core.on_reference(ReferenceInput(100.0, NMPC.Ts, *sample_horizon(shape, 100.0, NMPC.Ts, 20)))
    x = np.r_[shape(100.07)[0], shape(100.07)[1], 0.01, -0.02]
    st = StateInput(x, 0.09, 99.98, 100.01, 100.012, True, "rollout")
    core.on_state(st)
    ob = StateInput(np.array([1.0, 0.5, 0.9, -2.0, 0.1, 1.0]), 0.09, 99.98, 100.01, 100.012, True, "ballistic")
    core.on_obstacle(ob)
    req, info = core.prepare(100.02)
    msg = mpc_ros.request_to_msg(req, 100.02)
    assert len(msg.reference) == 9 * (NMPC.horizon + 1) and len(msg.x0) == 8 and len(msg.obstacle) == 6
    back = _wire(msg)
    r2 = mpc_ros.request_from_msg(back)
    np.testing.assert_allclose(r2.x0, req.x0)
    np.testing.assert_allclose(r2.ref_pos, req.ref_pos)
    np.testing.assert_allclose(r2.ref_vel, req.ref_vel)
    np.testing.assert_allclose(r2.ref_acc, req.ref_acc)
    np.testing.assert_allclose(r2.obstacle_pos, req.obstacle_pos)
    np.testing.assert_allclose(r2.obstacle_vel, req.obstacle_vel)
    np.testing.assert_allclose(r2.u_prev if r2.u_prev is not None else [], req.u_prev if req.u_prev is not None else [])
    assert r2.obstacle_active and r2.compensated and r2.seq == req.seq
    assert r2.time_budget == pytest.approx(req.time_budget)
    assert back.header.stamp.to_sec() == pytest.approx(100.02, abs=1e-6)

    opt = NmpcOptimizer(NMPC, MODEL)
    res = opt.solve(r2)
    got = mpc_ros.result_from_response(_wire(mpc_ros.response_msg(res)))
    assert got.solved and res.solved
    np.testing.assert_allclose(got.u, res.u)
    np.testing.assert_allclose(got.u_plan, res.u_plan)
    np.testing.assert_allclose(got.predicted_positions, res.predicted_positions)
    assert got.predicted_positions.shape == (NMPC.horizon + 1, 3)
    assert (got.solver, got.status, got.iterations) == (res.solver, res.status, res.iterations)
    assert got.solve_time == res.solve_time and got.min_obstacle_distance == res.min_obstacle_distance
    u, mode, seq, health = core.finish(got)
    d = _wire(mpc_ros.diagnostics_msg(got, 100.02, seq, mode, info["tau"], info["reference_offset"], core.predicted,
                                      health, core.plan_age))
    assert d.success and d.mode == mode and d.seq == seq == req.seq
    assert d.health == health == HEALTH_OPTIMAL and d.plan_age == 0.0
    c = _wire(mpc_ros.command_msg(u, mode, seq, 100.02, NMPC.Ts, health))
    assert (c.seq, c.mode, c.health) == (seq, mode, health) and c.onboard_stamp.to_sec() == 0.0
    np.testing.assert_allclose([c.thrust, c.roll, c.pitch], u)
    assert len(d.predicted_positions) == 3 * (NMPC.horizon + 1)
    assert d.header.stamp.to_sec() == pytest.approx(100.02, abs=1e-6)


def test_an_unsolved_answer_survives_the_wire():
    from paced5g_control.contract import MpcResult

    res = MpcResult(False, solver="rti_hpipm", status="injected", reason="solver_failure", solve_time=0.002)
    got = mpc_ros.result_from_response(_wire(mpc_ros.response_msg(res)))
    assert not got.solved and got.u is None and got.u_plan is None and got.predicted_positions is None
    assert got.reason == "solver_failure" and got.solve_time == 0.002 and math.isinf(got.min_obstacle_distance)


def test_malformed_request_arrays_are_rejected_by_the_optimizer():
    from paced5g_msgs.srv import SolveMpcRequest

    m = SolveMpcRequest()                    # empty x0 and reference
    req = mpc_ros.request_from_msg(m)
    assert np.all(np.isnan(req.x0)) and not req.obstacle_active
    res = NmpcOptimizer(NMPC, MODEL).solve(req)
    assert not res.solved and res.reason == "invalid_state"
    m.x0 = [0.0] * 8
    m.reference = [0.0] * (9 * NMPC.horizon + 4)       # not whole rows
    m.obstacle_active, m.obstacle = True, [1.0, 2.0]   # too short: an invalid obstacle, counted
    req = mpc_ros.request_from_msg(m)
    assert req.obstacle_active and np.all(np.isnan(req.obstacle_pos)) and np.all(np.isnan(req.obstacle_vel))
    opt = NmpcOptimizer(NMPC, MODEL)
    res = opt.solve(req)
    assert not res.solved and res.reason == "invalid_reference"
    m.reference = [0.0] * (9 * (NMPC.horizon + 1))      # whole rows (a reference at the origin)
    opt.solve(mpc_ros.request_from_msg(m))
    assert opt.counters["invalid_obstacle"] == 1 and opt.counters["obstacle_inactive"] == 0


def test_diagnostics_without_an_answer():
    d = mpc_ros.diagnostics_msg(None, 5.0, 3, 1, tau=0.1, reference_offset=0.02, health=HEALTH_BLIND, plan_age=0.7)
    assert d.seq == 3 and d.mode == 1 and d.tau == 0.1 and math.isinf(d.min_obstacle_distance)
    assert not d.success and len(d.predicted_positions) == 0
    d = _wire(d)
    assert d.health == HEALTH_BLIND and d.plan_age == 0.7


def test_a_predicted_state_brings_its_clock_offset():
    from paced5g_msgs.msg import PredictedState

    m = PredictedState()
    m.header.stamp = mpc_ros._time(10.0)
    m.measurement_stamp, m.measurement_received = mpc_ros._time(9.78), mpc_ros._time(10.0)
    m.active, m.predictor, m.tau = True, "rollout", 0.1
    st = mpc_ros.state_from_msg(_wire(m))
    assert st.clock_offset == 0.0 and st.clock_synced is False
    m.clock_offset, m.clock_synced = -0.2, True
    st = mpc_ros.state_from_msg(_wire(m))
    assert st.clock_offset == -0.2 and st.clock_synced is True and st.made_at == 10.0
