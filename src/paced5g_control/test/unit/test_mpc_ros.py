"""Message conversions of the mpc and optimizer nodes (need the generated messages, no master)."""
import math

import numpy as np
import pytest

pytest.importorskip("genpy")
pytest.importorskip("paced5g_msgs.srv")
pytest.importorskip("casadi")

from paced5g_control import mpc_ros  # noqa: E402
from paced5g_control.model import ModelParams  # noqa: E402
from paced5g_control.mpc_core import MpcConfig, MpcCore, ReferenceInput, StateInput  # noqa: E402
from paced5g_control.nmpc import NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import NmpcOptimizer  # noqa: E402
from paced5g_control.trajectory import make_shape, sample_horizon  # noqa: E402

NMPC = NmpcConfig(horizon=10)
MODEL = ModelParams()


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
    msg = mpc_ros.request_to_msg(req, 100.02, st, ob, core.state_time(st), NMPC.Ts)
    # serialise and parse like a TCPROS round trip
    import io

    buf = io.BytesIO()
    msg.serialize(buf)
    back = type(msg)()
    back.deserialize(buf.getvalue())
    r2 = mpc_ros.request_from_msg(back)
    np.testing.assert_allclose(r2.x0, req.x0)
    np.testing.assert_allclose(r2.ref_pos, req.ref_pos)
    np.testing.assert_allclose(r2.ref_acc, req.ref_acc)
    np.testing.assert_allclose(r2.obstacle_vel, req.obstacle_vel)
    assert r2.obstacle_active and r2.compensated and r2.seq == req.seq
    assert back.reference.header.stamp.to_sec() == pytest.approx(core.state_time(st), abs=1e-6)
    assert back.header.stamp.to_sec() == pytest.approx(100.02, abs=1e-6)

    res = NmpcOptimizer(NMPC, MODEL).solve(r2)
    resp = mpc_ros.response_msg(res, back, NMPC.Ts)
    assert resp.command.header.stamp == back.header.stamp and resp.command.seq == back.seq
    assert resp.command.duration == pytest.approx(NMPC.Ts)
    got = mpc_ros.result_from_response(resp)
    np.testing.assert_allclose(got.u, res.u)
    np.testing.assert_allclose(got.u_plan, res.u_plan)
    assert got.mode == res.mode and got.counters["requests"] == 1
    assert len(resp.diagnostics.predicted_positions) == NMPC.horizon + 1


def test_inactive_uav_state_is_rejected_by_the_optimizer():
    from paced5g_msgs.srv import SolveMpcRequest

    m = SolveMpcRequest()
    m.uav.active = False
    req = mpc_ros.request_from_msg(m)
    assert np.all(np.isnan(req.x0)) and not req.obstacle_active
    res = NmpcOptimizer(NMPC, MODEL).solve(req)
    assert res.reason == "invalid_state" and np.all(np.isfinite(res.u))


def test_diagnostics_without_an_answer():
    d = mpc_ros.diagnostics_msg(None, 5.0, 3, tau=0.1, reference_offset=0.02)
    assert d.seq == 3 and d.tau == 0.1 and math.isinf(d.min_obstacle_distance)
