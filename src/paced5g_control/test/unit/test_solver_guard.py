"""The optimizer's checks: injected solver failures are answered unsolved, never with a bad
command, and the MPC core's one fallback turns them into the shifted plan, then hover."""
import numpy as np
import pytest

pytest.importorskip("casadi")

from paced5g_control.contract import MpcRequest  # noqa: E402
from paced5g_control.mpc_core import MpcCore, ReferenceInput, StateInput  # noqa: E402
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import NmpcOptimizer  # noqa: E402
from paced5g_control.solvers import SolveOutput  # noqa: E402
from paced5g_msgs.modes import MODE_HOVER, MODE_OPTIMAL, MODE_SHIFTED, MODE_UNCOMPENSATED  # noqa: E402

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


class Pod:
    """The MPC core in front of the optimizer, as the mpc node has it (hover reference at p)."""

    def __init__(self, opt, p=(0.0, 1.0, 0.8)):
        self.opt, self.p = opt, np.asarray(p, float)
        self.core = MpcCore(MpcConfig(), CFG, MODEL)
        self.t = 0.0
        self.core.on_reference(ReferenceInput(0.0, CFG.Ts, *(np.zeros((200, 3)) for _ in range(3))))
        self.core.reference.positions[:] = self.p

    def step(self, predictor="rollout"):
        self.t += CFG.Ts
        x = np.r_[self.p + [0.3, 0.0, 0.0], 0.5, 0.0, 0.0, 0.0, 0.0]
        self.core.on_state(StateInput(x, 0.05, self.t - 0.02, self.t, self.t, True, predictor))
        req, _ = self.core.prepare(self.t)
        res = self.opt.solve(req)
        return res, self.core.finish(res)[:3]     # (u, mode, seq; health is test_mpc_core's)


@pytest.mark.parametrize("how", ["raise", "fail", "nan", "inf_state", "out_of_bounds"])
def test_failure_is_unsolved_and_the_core_falls_back_to_the_shifted_plan_then_hover(how):
    opt = NmpcOptimizer(CFG, MODEL)
    pod = Pod(opt)
    good, (u, mode, _) = pod.step()
    assert good.solved and mode == MODE_OPTIMAL
    plan = good.u_plan.copy()
    opt.backend.solve = Broken(opt.backend, how)
    u_prev = u
    for k in range(1, CFG.horizon):
        res, (u, mode, _) = pod.step()
        assert not res.solved and res.reason and res.u is None and res.u_plan is None
        assert mode == MODE_SHIFTED
        safe(u, u_prev)
        np.testing.assert_allclose(u, plan[k], atol=1e-12)   # that plan is feasible: nothing clipped
        u_prev = u
    for _ in range(3):                   # the plan is used up: hover, reached within the rate bounds
        res, (u, mode, _) = pod.step()
        assert not res.solved and mode == MODE_HOVER
        safe(u, u_prev)
        u_prev = u
    np.testing.assert_allclose(u, MODEL.hover_input(), atol=1e-12)
    counter = {"raise": "solver_exception", "fail": "solver_failure", "nan": "solver_non_finite",
               "inf_state": "solver_non_finite", "out_of_bounds": "solver_out_of_bounds"}[how]
    assert opt.counters[counter] == CFG.horizon + 2 and opt.counters["unsolved"] == CFG.horizon + 2
    assert pod.core.counters["mode_shifted"] == CFG.horizon - 1 and pod.core.counters["mode_hover"] == 3
    assert pod.core.counters["optimizer_unsolved"] == CFG.horizon + 2


def test_failure_without_any_plan_is_hover_within_the_rate_bounds():
    opt = NmpcOptimizer(CFG, MODEL)
    pod = Pod(opt)
    pod.step()
    opt.backend.solve = Broken(opt.backend, "raise")
    pod.core.plan.U = None                       # no plan left
    u_prev = np.array([0.4, 0.3, -0.3])
    pod.core.u_prev = u_prev
    res, (u, mode, _) = pod.step()
    assert not res.solved and mode == MODE_HOVER
    np.testing.assert_allclose(u, [MODEL.hover_thrust, 0.2, -0.2])
    assert res.u_plan is None and res.predicted_positions is None and pod.core.predicted is None


@pytest.mark.parametrize("field,value,counter", [
    ("x0", np.full(8, np.nan), "invalid_state"),
    ("ref_pos", np.zeros((3, 3)), "invalid_reference"),
    ("ref_vel", np.full((11, 3), np.inf), "invalid_reference"),
])
def test_invalid_request_is_a_counted_unsolved_answer(field, value, counter):
    opt = NmpcOptimizer(CFG, MODEL)
    opt.solve(request())
    req = request()
    setattr(req, field, value)
    res = opt.solve(req)
    assert not res.solved and res.reason == counter and res.u is None
    assert opt.counters[counter] == 1 and opt.counters["unsolved"] == 1


def test_invalid_obstacle_is_ignored_and_counted():
    opt = NmpcOptimizer(CFG, MODEL)
    res = opt.solve(request(obstacles=np.array([[np.nan, 0, 0, 0, 0, 0, 0.0]])))
    assert res.solved and opt.counters["invalid_obstacle"] == 1


def test_non_finite_or_out_of_range_u_prev_is_replaced():
    opt = NmpcOptimizer(CFG, MODEL)
    res = opt.solve(request(u_prev=np.array([np.nan, 0.0, 0.0])))
    safe(res.u, MODEL.hover_input())
    res = opt.solve(request(u_prev=np.array([5.0, 3.0, -3.0])))   # clipped into the bounds first
    safe(res.u, np.array([CFG.thrust_max, CFG.angle_max, -CFG.angle_max]))


def test_uncompensated_state_is_marked():
    opt = NmpcOptimizer(CFG, MODEL)
    pod = Pod(opt)
    res, (_, mode, _) = pod.step(predictor="none")
    assert res.solved and mode == MODE_UNCOMPENSATED and opt.counters["uncompensated"] == 1


def test_modes_match_the_message_definition():
    msg = pytest.importorskip("paced5g_msgs.msg")
    c = msg.ControlStamped
    assert (c.MODE_OPTIMAL, c.MODE_SHIFTED, c.MODE_HOVER, c.MODE_UNCOMPENSATED) == \
        (MODE_OPTIMAL, MODE_SHIFTED, MODE_HOVER, MODE_UNCOMPENSATED)
