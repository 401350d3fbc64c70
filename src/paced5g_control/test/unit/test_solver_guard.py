"""The optimizer's fallback chain: injected solver failures never give a bad command."""
import numpy as np
import pytest

pytest.importorskip("casadi")

from paced5g_control.model import ModelParams  # noqa: E402
from paced5g_control.nmpc import NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import (  # noqa: E402
    MODE_HOVER,
    MODE_OPTIMAL,
    MODE_SHIFTED,
    MODE_UNCOMPENSATED,
    MpcRequest,
    NmpcOptimizer,
)
from paced5g_control.solvers import SolveOutput  # noqa: E402

MODEL = ModelParams()
CFG = NmpcConfig(horizon=10)


def request(**kw):
    n = CFG.horizon + 1
    p = np.array([0.0, 1.0, 0.8])
    x0 = np.r_[p + [0.3, 0.0, 0.0], 0.5, 0.0, 0.0, 0.0, 0.0]
    kw.setdefault("u_prev", MODEL.hover_input())
    return MpcRequest(x0=x0, ref_pos=np.tile(p, (n, 1)), ref_vel=np.zeros((n, 3)), ref_acc=np.zeros((n, 3)), **kw)


def safe(u, u_prev):
    assert np.all(np.isfinite(u))
    assert np.all(u >= CFG.u_min) and np.all(u <= CFG.u_max)
    assert np.all(np.abs(u[1:] - u_prev[1:]) <= [CFG.dphi_max, CFG.dtheta_max])


class Broken:
    """Replaces backend.solve: raises, fails, or returns NaN / out-of-bounds results."""

    def __init__(self, backend, how):
        self.real, self.how = backend.solve, how

    def __call__(self, x0, u_prev, params):
        if self.how == "raise":
            raise RuntimeError("injected")
        out = self.real(x0, u_prev, params)
        U, X = out.U.copy(), out.X.copy()
        if self.how == "nan":
            U[0, 1] = np.nan
        elif self.how == "inf_state":
            X[3, 0] = np.inf
        elif self.how == "out_of_bounds":
            U[0, 0] = CFG.thrust_max * 2
        success = self.how != "fail"
        return SolveOutput(X, U, out.S, "injected_" + self.how, success, 1, 0.0, 0.0)


@pytest.mark.parametrize("how", ["raise", "fail", "nan", "inf_state", "out_of_bounds"])
def test_failure_falls_back_to_the_shifted_plan_then_hover(how):
    opt = NmpcOptimizer(CFG, MODEL)
    good = opt.solve(request())
    assert good.mode == MODE_OPTIMAL
    plan = good.u_plan.copy()
    opt.backend.solve = Broken(opt.backend, how)
    u_prev = good.u
    for k in range(1, CFG.horizon):
        res = opt.solve(request(u_prev=u_prev))
        assert res.mode == MODE_SHIFTED and not res.success and res.reason
        safe(res.u, u_prev)
        np.testing.assert_allclose(res.u, plan[k], atol=1e-12)   # that plan is feasible: nothing clipped
        u_prev = res.u
    for _ in range(3):                   # the plan is used up: hover, reached within the rate bounds
        res = opt.solve(request(u_prev=u_prev))
        assert res.mode == MODE_HOVER
        safe(res.u, u_prev)
        u_prev = res.u
    np.testing.assert_allclose(res.u, MODEL.hover_input(), atol=1e-12)
    counter = {"raise": "solver_exception", "fail": "solver_failure", "nan": "solver_non_finite",
               "inf_state": "solver_non_finite", "out_of_bounds": "solver_out_of_bounds"}[how]
    assert opt.counters[counter] == CFG.horizon + 2
    assert opt.counters["fallback_shifted"] == CFG.horizon - 1 and opt.counters["fallback_hover"] == 3


def test_failure_without_any_plan_is_hover_within_the_rate_bounds():
    opt = NmpcOptimizer(CFG, MODEL)
    opt.backend.solve = Broken(opt.backend, "raise")
    u_prev = np.array([0.4, 0.3, -0.3])
    res = opt.solve(request(u_prev=u_prev))
    assert res.mode == MODE_HOVER
    np.testing.assert_allclose(res.u, [MODEL.hover_thrust, 0.2, -0.2])
    assert res.u_plan is None and res.predicted_positions is None


@pytest.mark.parametrize("field,value,counter", [
    ("x0", np.full(8, np.nan), "invalid_state"),
    ("ref_pos", np.zeros((3, 3)), "invalid_reference"),
    ("ref_vel", np.full((11, 3), np.inf), "invalid_reference"),
])
def test_invalid_request_is_a_counted_fallback(field, value, counter):
    opt = NmpcOptimizer(CFG, MODEL)
    opt.solve(request())
    req = request()
    setattr(req, field, value)
    res = opt.solve(req)
    assert res.mode == MODE_SHIFTED and res.reason == counter
    assert opt.counters[counter] == 1
    safe(res.u, MODEL.hover_input())


def test_invalid_obstacle_is_ignored_and_counted():
    opt = NmpcOptimizer(CFG, MODEL)
    res = opt.solve(request(obstacle_active=True, obstacle_pos=np.array([np.nan, 0, 0]), obstacle_vel=np.zeros(3)))
    assert res.mode == MODE_OPTIMAL and opt.counters["invalid_obstacle"] == 1


def test_non_finite_or_out_of_range_u_prev_is_replaced():
    opt = NmpcOptimizer(CFG, MODEL)
    res = opt.solve(request(u_prev=np.array([np.nan, 0.0, 0.0])))
    safe(res.u, MODEL.hover_input())
    res = opt.solve(request(u_prev=np.array([5.0, 3.0, -3.0])))   # clipped into the bounds first
    safe(res.u, np.array([CFG.thrust_max, CFG.angle_max, -CFG.angle_max]))


def test_uncompensated_state_is_marked():
    opt = NmpcOptimizer(CFG, MODEL)
    assert opt.solve(request(compensated=False)).mode == MODE_UNCOMPENSATED


def test_modes_match_the_message_definition():
    msg = pytest.importorskip("paced5g_msgs.msg")
    c = msg.ControlStamped
    assert (c.MODE_OPTIMAL, c.MODE_SHIFTED, c.MODE_HOVER, c.MODE_UNCOMPENSATED) == \
        (MODE_OPTIMAL, MODE_SHIFTED, MODE_HOVER, MODE_UNCOMPENSATED)
