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

# rospy.numpy_msg's generated code calls ndarray.tostring, deprecated since NumPy 1.19 (mpc_ros.NUMPY_WIRE)
pytestmark = pytest.mark.filterwarnings("ignore:tostring:DeprecationWarning")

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
    assert len(msg.reference) == 9 * (NMPC.horizon + 1) and len(msg.x0) == 8 and len(msg.obstacles) == 7
    back = _wire(msg)
    r2 = mpc_ros.request_from_msg(back)
    np.testing.assert_allclose(r2.x0, req.x0)
    np.testing.assert_allclose(r2.ref_pos, req.ref_pos)
    np.testing.assert_allclose(r2.ref_vel, req.ref_vel)
    np.testing.assert_allclose(r2.ref_acc, req.ref_acc)
    np.testing.assert_array_equal(r2.obstacles, req.obstacles)
    np.testing.assert_allclose(r2.u_prev if r2.u_prev is not None else [], req.u_prev if req.u_prev is not None else [])
    assert r2.compensated and r2.seq == req.seq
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
    assert np.all(np.isnan(req.x0)) and req.obstacles is None
    res = NmpcOptimizer(NMPC, MODEL).solve(req)
    assert not res.solved and res.reason == "invalid_state"
    m.x0 = [0.0] * 8
    m.reference = [0.0] * (9 * NMPC.horizon + 4)       # not whole rows
    m.obstacles = [1.0, 2.0]                           # not whole rows of 7: an invalid obstacle, counted
    req = mpc_ros.request_from_msg(m)
    assert req.obstacles.shape == (1, 7) and np.all(np.isnan(req.obstacles))
    opt = NmpcOptimizer(NMPC, MODEL)
    res = opt.solve(req)
    assert not res.solved and res.reason == "invalid_reference"
    m.reference = [0.0] * (9 * (NMPC.horizon + 1))      # whole rows (a reference at the origin)
    opt.solve(mpc_ros.request_from_msg(m))
    assert opt.counters["invalid_obstacle"] == 1 and opt.counters["obstacle_inactive"] == 1   # solved without it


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


# --- the cheap crossing (#16): numpy arrays on the wire, the reference read from its bytes ------------
def _bytes(msg):
    import io

    buf = io.BytesIO()
    msg.serialize(buf)
    return buf.getvalue()


def _reference_msg(n, stamp, shape_name="fast_circle", frame="world"):
    from paced5g_msgs.msg import ReferenceHorizon, ReferencePoint

    P, V, A = sample_horizon(make_shape({"shape": shape_name}), 100.0, NMPC.Ts, n)
    m = ReferenceHorizon()
    m.header.stamp, m.header.frame_id, m.dt, m.shape = stamp, frame, NMPC.Ts, shape_name
    for i in range(n):
        q = ReferencePoint()
        q.position.x, q.position.y, q.position.z = P[i]
        q.velocity.x, q.velocity.y, q.velocity.z = V[i]
        q.acceleration.x, q.acceleration.y, q.acceleration.z = A[i]
        m.points.append(q)
    return m


@pytest.mark.parametrize("n, frame", [(72, "world"), (2, ""), (31, "a much longer frame name")])
def test_a_reference_read_from_its_bytes_equals_the_genpy_path(n, frame):
    import genpy

    stamp = genpy.Time(1734567890, 123456789)
    m = _reference_msg(n, stamp, frame=frame)
    raw = _bytes(m)
    ref, (secs, nsecs) = mpc_ros.reference_from_bytes(raw)
    want = mpc_ros.reference_from_msg(_wire(m))
    assert (secs, nsecs) == (1734567890, 123456789)
    assert ref.stamp == want.stamp and ref.dt == want.dt
    for a, b in zip(ref[2:], want[2:]):
        assert a.shape == (n, 3)
        np.testing.assert_array_equal(a, b)
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    assert core.on_reference(ref) is (n >= 2)


def test_bytes_that_are_not_one_reference_are_an_error():
    raw = _bytes(_reference_msg(5, mpc_ros._time(3.0)))
    for bad in (raw[:-8], raw + b"\0" * 8, raw[:10], b""):
        with pytest.raises(ValueError):
            mpc_ros.reference_from_bytes(bad)
    assert mpc_ros.REFERENCE_MD5 == __import__("paced5g_msgs.msg", fromlist=["x"]).ReferenceHorizon._md5sum, \
        "ReferenceHorizon changed: check reference_from_bytes' layout, then its md5"


def test_the_request_carries_numpy_arrays_and_the_commands_stamp_to_the_nanosecond():
    import genpy

    from paced5g_msgs.srv import SolveMpcRequest, SolveMpcResponse

    shape = make_shape({"shape": "fast_circle"})
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    core.on_reference(ReferenceInput(100.0, NMPC.Ts, *sample_horizon(shape, 100.0, NMPC.Ts, 20)))
    core.on_state(StateInput(np.r_[shape(100.07)[0], shape(100.07)[1], 0.0, 0.0], 0.09, 99.98, 100.01, 100.012,
                             True, "rollout"))
    req, _ = core.prepare(100.02)
    stamp = genpy.Time(1734567890, 123456789)        # float seconds would lose the last digits
    msg = mpc_ros.request_to_msg(req, stamp)
    assert msg.header.stamp is stamp
    if mpc_ros.NUMPY_WIRE:
        for f in ("x0", "reference", "obstacles", "u_prev", "disturbance"):
            assert isinstance(getattr(msg, f), np.ndarray), f
    raw = _bytes(msg)
    plain = SolveMpcRequest().deserialize(raw)         # the same wire format as the plain classes
    assert plain.header.stamp == stamp and len(plain.reference) == 9 * (NMPC.horizon + 1)
    assert raw == _bytes(plain)
    back = mpc_ros.request_from_msg(mpc_ros.Request().deserialize(raw))
    np.testing.assert_array_equal(back.ref_pos, req.ref_pos)
    np.testing.assert_array_equal(back.x0, req.x0)
    res = NmpcOptimizer(NMPC, MODEL).solve(back)       # the solver takes the read-only views of the bytes
    assert res.solved
    rraw = _bytes(mpc_ros.response_msg(res))
    assert rraw == _bytes(SolveMpcResponse().deserialize(rraw))
    got = mpc_ros.result_from_response(mpc_ros.Response().deserialize(rraw))
    np.testing.assert_array_equal(got.u_plan, res.u_plan)
    assert got.u_plan.shape == (NMPC.horizon, 3)


def test_several_obstacles_cross_the_service_and_predicted_obstacles_become_rows():
    """PredictedObstacles -> the core's set (only state.active ones are candidates) -> the
    request's M x 7 rows with their margins -> SolveMpc on the wire -> the same rows; the
    optimizer solves them as they came."""
    import genpy

    from paced5g_msgs.msg import PredictedObstacle, PredictedObstacles

    msg = PredictedObstacles()
    msg.header.stamp = genpy.Time.from_sec(100.012)
    for i, (p, v, active) in enumerate((((1.0, 1.0, 0.6), (-2.0, 0.0, 3.0), True),
                                        ((0.0, 2.0, 0.5), (0.0, -2.0, 3.0), True),
                                        ((5.0, 5.0, 1.0), (0.0, 0.0, 0.0), False))):
        o = PredictedObstacle()
        o.id, o.position_sigma, o.velocity_sigma, o.track = 10 + i, 0.004, 0.03, "confirmed" if active else "ended"
        o.state.position.x, o.state.position.y, o.state.position.z = p
        o.state.velocity.x, o.state.velocity.y, o.state.velocity.z = v
        o.state.active = active
        msg.obstacles.append(o)
    obs = mpc_ros.obstacles_from_msg(_wire(msg))
    assert obs.made_at == pytest.approx(100.012) and [o.id for o in obs.obstacles] == [10, 11, 12]
    assert [o.active for o in obs.obstacles] == [True, True, False]
    np.testing.assert_allclose(obs.obstacles[1].x, [0.0, 2.0, 0.5, 0.0, -2.0, 3.0])
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    core.on_reference(ReferenceInput(100.0, NMPC.Ts, *sample_horizon(make_shape({"shape": "hover"}), 100.0,
                                                                      NMPC.Ts, 20)))
    core.on_state(StateInput(np.r_[0.0, 1.0, 0.8, np.zeros(5)], 0.09, 99.98, 100.01, 100.012, True, "rollout"))
    assert core.on_obstacles(obs, 100.013)
    req, _ = core.prepare(100.02)
    assert req.obstacles.shape == (2, 7) and np.all(req.obstacles[:, 6] > 0)   # the inactive one left out
    back = mpc_ros.request_from_msg(_wire(mpc_ros.request_to_msg(req, 100.02)))
    np.testing.assert_array_equal(back.obstacles, req.obstacles)
    opt = NmpcOptimizer(NMPC, MODEL)
    res = opt.solve(back)
    assert res.solved and math.isfinite(res.min_obstacle_distance) and opt.counters["invalid_obstacle"] == 0
    req.obstacles = None
    assert mpc_ros.request_from_msg(_wire(mpc_ros.request_to_msg(req, 100.02))).obstacles is None
