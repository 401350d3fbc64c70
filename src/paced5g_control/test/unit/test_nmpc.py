"""The NMPC formulation and its solvers (no code generation here: CasADi's SX virtual machine)."""
import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from paced5g_control.contract import MpcRequest  # noqa: E402
from paced5g_control.model import dynamics, integrate  # noqa: E402
from paced5g_control.nmpc import NmpcProblem, obstacle_path, reference_states  # noqa: E402
from paced5g_control.params import ModelParams, NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import BOUND_TOL, NmpcOptimizer  # noqa: E402
from paced5g_control.trajectory import make_shape, sample_horizon  # noqa: E402

MODEL = ModelParams()
TOL = BOUND_TOL


def hover_request(cfg, p=(0.0, 1.0, 0.8), x0=None, **kw):
    n = cfg.horizon + 1
    x0 = np.r_[p, np.zeros(5)] if x0 is None else np.asarray(x0, float)
    return MpcRequest(x0=x0, ref_pos=np.tile(p, (n, 1)), ref_vel=np.zeros((n, 3)), ref_acc=np.zeros((n, 3)),
                      u_prev=MODEL.hover_input(), **kw)


def ball(p, v, extra=0.0):
    """One obstacle row [p, v, r_extra] of MpcRequest.obstacles."""
    return np.array([list(p) + list(v) + [extra]], dtype=float)


def check_bounds(U, u_prev, cfg):
    """Every stage inside the input bounds, every step (from u_prev on) inside the rate bounds."""
    assert np.all(U >= cfg.u_min - TOL) and np.all(U <= cfg.u_max + TOL)
    dU = np.diff(np.vstack([u_prev, U])[:, 1:3], axis=0)
    assert np.all(np.abs(dU[:, 0]) <= cfg.dphi_max + TOL)
    assert np.all(np.abs(dU[:, 1]) <= cfg.dtheta_max + TOL)


def test_config_uses_the_crazyflie_thrust_map_and_rejects_unknown_keys():
    cc = pytest.importorskip("paced5g_msgs.crazyflie_cmd")
    cfg = NmpcConfig.from_dict({"thrust_max_pwm": 60000, "thrust_min_pwm": 10000})
    assert cfg.thrust_max == pytest.approx(cc.pwm_to_thrust(60000)) == pytest.approx(0.5568, abs=1e-3)
    assert cfg.thrust_min == pytest.approx(cc.pwm_to_thrust(10000))
    with pytest.raises(ValueError, match=r"nmpc: unknown parameter\(s\) Q_z"):
        NmpcConfig.from_dict({"Q_z": 1})
    with pytest.raises(ValueError, match="Q_x"):
        NmpcConfig.from_dict({"Q_x": [1, 2, 3]})


def test_pack_split_join_round_trip_and_parameter_layout():
    cfg = NmpcConfig(horizon=5)
    pr = NmpcProblem(cfg, MODEL)
    rng = np.random.default_rng(0)
    w = rng.normal(size=pr.nw)
    Z, U, S = pr.split(w)
    np.testing.assert_array_equal(pr.join(Z, U, S), w)
    # the parameter vector lands where the symbolic unpacking expects it
    x0, up = rng.normal(size=8), rng.normal(size=3)
    xr, ur, ob = rng.normal(size=(6, 8)), rng.normal(size=(5, 3)), rng.normal(size=(3, 6, 3))
    d, extra = rng.normal(size=3), [0.01, 0.02, 0.0]
    p = pr.pack_params(x0, up, xr, ur, ob, [True, True, False], d, extra)
    x0s, ups, xrs, urs, obs, act, ex, ds = pr.unpack_params_sym(pr.P)
    parts = ca.Function("u", [pr.P], [x0s, ups, xrs, urs] + obs + [act, ex, ds])(p)
    assert len(parts) == 4 + 3 + 3 and p.size == pr.np_
    for got, want in zip(parts, (x0, up, xr, ur, ob[0], ob[1], ob[2], [1.0, 1.0, 0.0], extra, d)):
        np.testing.assert_allclose(np.asarray(got).reshape(np.shape(want)), want)
    np.testing.assert_array_equal(pr.disturbance_from_params(p), d)
    paths, active, got_extra = pr.obstacles_from_params(p)
    np.testing.assert_array_equal(paths, ob)
    assert active.tolist() == [True, True, False] and got_extra.tolist() == extra
    assert pr.obstacle_from_params(p)[1] is True
    # the empty slot's sphere rows lose their upper bound, the others keep theirs
    _, ubg = pr.constraint_bounds(p)
    rows = pr.sphere_rows.reshape(pr.N, pr.K)
    assert np.all(ubg[rows[:, :2]] == 0.0) and np.all(np.isinf(ubg[rows[:, 2]]))


def test_prediction_is_the_model_integrated_with_rk4():
    cfg = NmpcConfig(horizon=10)
    pr = NmpcProblem(cfg, MODEL)
    x0 = np.array([0, 0, 1, 0.3, -0.2, 0.1, 0.05, -0.05])
    U = np.tile([0.3, 0.1, -0.1], (10, 1))
    X = pr.simulate(x0, MODEL.hover_input(), U)
    ref = x0
    for k in range(10):
        ref = integrate(ref, U[k], MODEL, cfg.Ts, max_step=cfg.Ts / 50)
    np.testing.assert_allclose(X[-1], ref, atol=1e-5)


def test_obstacle_path_is_exact_free_fall():
    cfg = NmpcConfig(horizon=60)
    path = obstacle_path([1, 2, 3], [0.5, 0, 2], cfg)
    t = 60 * cfg.Ts
    np.testing.assert_allclose(path[-1], [1 + 0.5 * t, 2, 3 + 2 * t - 0.5 * 9.81 * t * t])


def test_feedforward_reference_inverts_the_model():
    cfg = NmpcConfig(horizon=30, input_reference="feedforward")
    shape = make_shape({"shape": "fast_circle"})
    P, V, A = sample_horizon(shape, 1.0, cfg.Ts, 30)
    x_ref, u_ref = reference_states(P, V, A, MODEL, cfg)
    for k in (0, 7, 29):
        x = np.r_[P[k], V[k], x_ref[k, 6:8]]
        np.testing.assert_allclose(dynamics(x, u_ref[k], MODEL)[3:6], A[k], atol=1e-9)
    x_ref, u_ref = reference_states(P, V, A, MODEL, NmpcConfig(horizon=30))
    np.testing.assert_allclose(u_ref, np.tile(MODEL.hover_input(), (30, 1)))
    assert np.all(x_ref[:, 6:8] == 0)


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_holds_hover_at_equilibrium(solver):
    cfg = NmpcConfig()
    opt = NmpcOptimizer(cfg, MODEL, solver)
    req = hover_request(cfg)
    for _ in range(3):
        res = opt.solve(req)
        assert res.solved
        np.testing.assert_allclose(res.u, MODEL.hover_input(), atol=1e-5)
        np.testing.assert_allclose(res.predicted_positions, np.tile(req.ref_pos[0], (cfg.horizon + 1, 1)), atol=1e-5)


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_every_stage_respects_input_and_rate_bounds(solver):
    """A target 3 m away, up and sideways, from a tilted, moving start saturates everything."""
    cfg = NmpcConfig(horizon=40)
    opt = NmpcOptimizer(cfg, MODEL, solver)
    x0 = np.array([0, 0, 0.5, -1.0, 1.0, -0.5, 0.2, -0.2])
    u_prev = np.array([0.2, 0.25, -0.25])
    req = hover_request(cfg, p=(3.0, -3.0, 3.0), x0=x0)
    req.u_prev = u_prev
    res = opt.solve(req)
    assert res.solved
    check_bounds(res.u_plan, u_prev, cfg)
    # the bounds are active: the plan really pushes against them
    assert res.u_plan[:, 0].max() == pytest.approx(cfg.thrust_max, abs=1e-4)
    assert np.abs(np.diff(res.u_plan[:, 1])).max() == pytest.approx(cfg.dphi_max, abs=1e-4)
    for _ in range(5):      # and stay so as the RTI iterates along
        req.u_prev = res.u
        res = opt.solve(req)
        check_bounds(res.u_plan, req.u_prev, cfg)


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_predicted_path_stays_outside_the_sphere_when_the_obstacle_sits_on_the_reference(solver):
    cfg = NmpcConfig(obstacle_gravity=0.0)          # a ball hanging still on the reference
    opt = NmpcOptimizer(cfg, MODEL, solver)
    target = np.array([0.0, 1.0, 0.8])
    x0 = np.r_[target + [-0.6, 0, 0], np.zeros(5)]
    req = hover_request(cfg, p=target, x0=x0, obstacles=ball(target, np.zeros(3)))
    for _ in range(8):      # the RTI converges over a few steps on a fixed problem
        res = opt.solve(req)
        assert res.solved
        req.u_prev = res.u
    d = np.linalg.norm(res.predicted_positions[1:] - target, axis=1)
    assert d.min() >= cfg.r_s + cfg.r_d - 2e-3, d.min()
    assert res.obstacle_violation <= 2e-3
    # it goes as close as allowed: the constraint, not the cost, decides
    assert d.min() <= cfg.r_s + cfg.r_d + 0.02
    check_bounds(res.u_plan, req.u_prev, cfg)


def test_thrown_ball_crossing_the_reference_is_avoided_over_the_horizon():
    cfg = NmpcConfig()
    opt = NmpcOptimizer(cfg, MODEL, "ipopt")
    target = np.array([0.0, 1.0, 0.8])
    T = 0.6    # the ball passes through the reference point T seconds from now
    p0 = target + [1.5, 0.0, -0.2]
    v0 = (target - p0) / T + [0, 0, 0.5 * 9.81 * T]
    req = hover_request(cfg, p=target, obstacles=ball(p0, v0))
    res = opt.solve(req)
    path = obstacle_path(p0, v0, cfg)
    d = np.linalg.norm(res.predicted_positions[1:] - path[1:], axis=1)
    assert d.min() >= cfg.r_s + cfg.r_d - 1e-3
    assert res.min_obstacle_distance == pytest.approx(d.min(), abs=1e-9)


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_sudden_obstacle_inside_the_sphere_is_not_infeasible(solver):
    cfg = NmpcConfig(obstacle_gravity=0.0)
    opt = NmpcOptimizer(cfg, MODEL, solver)
    p = np.array([0.0, 1.0, 0.8])
    req = hover_request(cfg, p=p, obstacles=ball(p + [0.05, 0, 0], np.zeros(3)))
    res = opt.solve(req)
    assert res.solved, res.status
    assert np.all(np.isfinite(res.u))
    check_bounds(res.u_plan, req.u_prev, cfg)
    # the violation is reported, and the plan gets out of the sphere
    assert res.obstacle_violation > 0.1
    d = np.linalg.norm(res.predicted_positions - (p + [0.05, 0, 0]), axis=1)
    assert d[-1] >= cfg.r_s + cfg.r_d - 1e-3
    assert d[-1] > d[1]


def test_panoc_solves_the_same_problem():
    cfg = NmpcConfig(horizon=20)
    opt = NmpcOptimizer(cfg, MODEL, "panoc")
    x0 = np.r_[0.2, 0.9, 0.7, np.zeros(5)]
    req = hover_request(cfg, x0=x0)
    res = opt.solve(req)
    ref = NmpcOptimizer(cfg, MODEL, "ipopt").solve(req)
    assert res.solved, res.status
    check_bounds(res.u_plan, req.u_prev, cfg)
    np.testing.assert_allclose(res.u, ref.u, atol=2e-3)
    assert res.cost == pytest.approx(ref.cost, rel=2e-2)


def test_euler_transcription_is_the_papers_forward_euler():
    cfg = NmpcConfig(horizon=3, integrator="euler")
    pr = NmpcProblem(cfg, MODEL)
    x0 = np.array([0, 0, 1, 0.3, 0, 0, 0.1, 0])
    u = np.array([0.3, 0.0, 0.1])
    X = pr.simulate(x0, MODEL.hover_input(), np.tile(u, (3, 1)))
    np.testing.assert_allclose(X[1], x0 + cfg.Ts * dynamics(x0, u, MODEL), atol=1e-12)
    assert math.isfinite(X[-1].sum())


def test_rti_iterates_again_when_a_new_ball_leaves_its_first_step_inside_the_sphere():
    cfg = NmpcConfig()
    target = np.array([0.0, 1.0, 0.8])
    T = 0.6
    p0 = target + [1.5, 0.0, -0.2]
    v0 = (target - p0) / T + [0, 0, 0.5 * 9.81 * T]
    viol = {}
    for extra in (0, 2):
        opt = NmpcOptimizer(cfg, MODEL, "rti_hpipm", {"extra_iterations": extra})
        for _ in range(3):
            opt.solve(hover_request(cfg, p=target))          # converged hover, no ball yet
        res = opt.solve(hover_request(cfg, p=target, obstacles=ball(p0, v0)))
        viol[extra] = (res.obstacle_violation, res.iterations)
    assert viol[0][1] == 1 and viol[0][0] > 0.05           # one step is not enough ...
    assert 1 < viol[2][1] <= 3 and viol[2][0] <= 0.02       # ... the extra ones are


@pytest.mark.parametrize("d", [(0.0, 0.0, -1.0), (0.4, -0.3, 0.5)])
def test_the_bias_is_a_parameter_the_plan_cancels_at_hover(d):
    """With the observer's d in the model, holding a point takes the input that balances gravity
    and d (model.hover_input), not the nominal hover, and the plan stays at the point."""
    cfg = NmpcConfig(horizon=20)
    d = np.array(d)
    opt = NmpcOptimizer(cfg, MODEL)
    hover_d = MODEL.hover_input(d)
    req = hover_request(cfg, x0=np.r_[0.0, 1.0, 0.8, 0, 0, 0, MODEL.k_phi * hover_d[1], MODEL.k_theta * hover_d[2]],
                        disturbance=d)
    req.u_prev = hover_d
    for _ in range(5):
        res = opt.solve(req)
    assert res.solved
    np.testing.assert_allclose(res.u, hover_d, atol=2e-3)
    assert np.abs(res.predicted_positions - [0.0, 1.0, 0.8]).max() < 2e-3
    nominal = MODEL.hover_input()
    assert abs(hover_d[0] - nominal[0]) > 0.01 or np.abs(hover_d[1:]).max() > 0.01   # the test can tell


def test_a_malformed_bias_is_counted_and_solved_as_zero():
    cfg = NmpcConfig(horizon=10)
    opt = NmpcOptimizer(cfg, MODEL)
    res = opt.solve(hover_request(cfg, disturbance=np.array([np.nan, 0.0, 0.0])))
    assert res.solved and opt.counters["invalid_disturbance"] == 1
