"""K obstacles in the NMPC (issue 17): several spheres, empty slots that change nothing, the
margins and the choice of obstacles in the mpc, bad rows (interpreted solvers, no compiler)."""
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from paced5g_control.contract import MpcRequest  # noqa: E402
from paced5g_control.mpc_core import MpcCore, ReferenceInput, StateInput  # noqa: E402
from paced5g_control.nmpc import obstacle_path  # noqa: E402
from paced5g_control.obstacle_selection import ObstacleInput, ObstacleSet, select  # noqa: E402
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig  # noqa: E402
from paced5g_control.solver_guard import NmpcOptimizer  # noqa: E402

MODEL = ModelParams()
P = np.array([0.0, 1.0, 0.8])


def request(cfg, rows, x0=None):
    n = cfg.horizon + 1
    return MpcRequest(x0=np.r_[P, np.zeros(5)] if x0 is None else x0, ref_pos=np.tile(P, (n, 1)),
                      ref_vel=np.zeros((n, 3)), ref_acc=np.zeros((n, 3)), u_prev=MODEL.hover_input(),
                      obstacles=None if rows is None else np.asarray(rows, dtype=float))


def thrown_at(target, start, flight, g=9.81, extra=0.0):
    """The row [p, v, r_extra] of a ball from ``start`` that reaches ``target`` after ``flight`` s."""
    start, target = np.asarray(start, float), np.asarray(target, float)
    v = (target - start) / flight + np.array([0.0, 0.0, 0.5 * g * flight])
    return np.r_[start, v, extra]


def distances(res, row, cfg):
    """Distance of the plan's positions j = 1..N to the ball of ``row`` along its path."""
    path = obstacle_path(row[0:3], row[3:6], cfg)
    return np.linalg.norm(res.predicted_positions[1:] - path[1:], axis=1)


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_two_balls_from_two_sides_are_both_kept_outside(solver):
    """Ball a from +x reaches the drone's place in 0.7 s; the plan that dodges it alone (K = 1)
    is where ball b, thrown from -y, arrives 0.8 s from now (aimed at where the drone will be).
    Given both, the plan keeps both outside their spheres (>= r_s + r_d within 2 cm of slack).
    The Gauss-Newton SQP converged (20 iterations from the cold hover guess; 8 still leave the
    plan 27 cm inside a: in flight the real-time iteration gets there over the steps)."""
    cfg = NmpcConfig(horizon=36, max_obstacles=3)                        # 1.2 s: both balls and after
    opts = {"iterations": 20} if solver == "rti_hpipm" else None
    a = thrown_at(P, P + [1.5, 0.0, -0.2], 0.7)
    one = NmpcOptimizer(NmpcConfig(horizon=36, max_obstacles=1), MODEL, solver, opts).solve(request(cfg, [a]))
    assert one.solved and distances(one, a, cfg).min() >= cfg.r_s + cfg.r_d - 0.02
    dodge = one.predicted_positions[24]                                   # where it goes to be at 0.8 s
    assert np.linalg.norm(dodge - P) > 0.2
    b = thrown_at(dodge, dodge + [0.0, -1.5, -0.2], 0.8)
    assert distances(one, b, cfg).min() < 0.01                           # the one-ball plan meets b
    res = NmpcOptimizer(cfg, MODEL, solver, opts).solve(request(cfg, [a, b]))
    assert res.solved, res.status
    da, db = distances(res, a, cfg), distances(res, b, cfg)
    assert da.min() >= cfg.r_s + cfg.r_d - 0.02 and db.min() >= cfg.r_s + cfg.r_d - 0.02, (da.min(), db.min())
    assert res.min_obstacle_distance == pytest.approx(min(da.min(), db.min()), abs=1e-9)   # the worst of the two


@pytest.mark.parametrize("solver", ["rti_hpipm", "ipopt"])
def test_empty_slots_change_nothing(solver):
    """K = 3 with one ball equals K = 1 with that ball, step after step (warm starts included),
    with the ball pushing the plan (its sphere row is binding) and after it has gone."""
    a = thrown_at(P, P + [1.2, 0.3, -0.2], 0.5, extra=0.02)
    # IPOPT to 1e-10: at its shipped tol (1e-6) the two runs differ by up to 7e-6 in the inputs,
    # its own convergence noise (the empty slots are free rows in its KKT system); HPIPM masks
    # them out and agrees to 1e-11 with the shipped options
    opts = {"ipopt": {"tol": 1e-10}} if solver == "ipopt" else None
    plans = {}
    for K in (1, 3):
        cfg = NmpcConfig(horizon=30, max_obstacles=K)
        opt = NmpcOptimizer(cfg, MODEL, solver, opts)
        out = []
        for k in range(5):
            res = opt.solve(request(cfg, [a] if k < 3 else None))
            assert res.solved, res.status
            out.append(res.u_plan)
            if k == 0:
                assert res.min_obstacle_distance < cfg.r_s + cfg.r_d + 0.03   # the sphere shapes the plan
        plans[K] = np.array(out)
    assert np.abs(plans[1][0] - plans[1][3]).max() > 1e-3                # the ball moved the plan
    np.testing.assert_allclose(plans[3], plans[1], rtol=0, atol=1e-6)


def test_the_margin_grows_the_sphere():
    """r_extra is added to r_s + r_d: a 5 cm margin keeps the plan 5 cm farther away."""
    cfg = NmpcConfig(obstacle_gravity=0.0)
    ball = np.r_[P + [0.1, 0.0, 0.0], 0.0, 0.0, 0.0]                      # hanging beside the drone
    near = {}
    for extra in (0.0, 0.05):
        opt = NmpcOptimizer(cfg, MODEL, "rti_hpipm", {"iterations": 10})
        res = opt.solve(request(cfg, [np.r_[ball[:6], extra]]))
        near[extra] = distances(res, np.r_[ball[:6], extra], cfg)[-1]     # where the plan settles
    assert near[0.0] == pytest.approx(cfg.r_s + cfg.r_d, abs=0.01)
    assert near[0.05] == pytest.approx(cfg.r_s + cfg.r_d + 0.05, abs=0.01)


def test_bad_rows_are_dropped_and_counted_never_a_nan_command():
    cfg = NmpcConfig(horizon=20, max_obstacles=2)
    opt = NmpcOptimizer(cfg, MODEL, "rti_hpipm")
    good = thrown_at(P, P + [1.2, 0.0, -0.2], 0.5)
    bad = good.copy()
    bad[3] = math.nan
    res = opt.solve(request(cfg, [bad, good]))
    assert res.solved and np.all(np.isfinite(res.u)) and opt.counters["invalid_obstacle"] == 1
    assert math.isfinite(res.min_obstacle_distance)                       # the good one is still avoided
    res = opt.solve(request(cfg, [good, good + [0.5, 0, 0, 0, 0, 0, 0], good + [1, 0, 0, 0, 0, 0, 0]]))
    assert res.solved and opt.counters["obstacles_over_capacity"] == 1   # K = 2: the third (last) dropped
    res = opt.solve(request(cfg, np.ones(6)))                              # not rows of 7
    assert res.solved and opt.counters["invalid_obstacle"] == 2 and math.isinf(res.min_obstacle_distance)
    res = opt.solve(request(cfg, [np.r_[good[:6], -0.1]]))                # a negative margin: taken as 0
    assert res.solved and opt.counters["invalid_obstacle_margin"] == 1


# --- the mpc's side: which obstacles, with what margin ----------------------------------------

def ob(i, p, v, sp=0.0, sv=0.0, active=True):
    return ObstacleInput(i, np.r_[p, v].astype(float), sp, sv, active)


def test_the_k_nearest_to_the_drone_path_are_taken_with_their_margins():
    nmpc, mpc = NmpcConfig(max_obstacles=2), MpcConfig(obstacle_k_sigma=2.0, obstacle_margin_max=0.1)
    x0 = np.r_[P, 0.5, 0.0, 0.0, 0.0, 0.0]                                # flying +x at 0.5 m/s
    meets = thrown_at(P + [0.5, 0, 0], P + [1.5, 0.0, 0.0], 1.0)          # meets it at t = 1 s
    behind = thrown_at(P + [-0.5, 0, 0], P + [-1.5, 0.0, 0.0], 1.0)       # where it was 1 s ago
    far = thrown_at(P + [0, 3, 0], P + [0, 4, 0], 1.0)
    obstacles = [ob(7, far[:3], far[3:6]), ob(3, behind[:3], behind[3:6], 0.01, 0.02),
                 ob(5, meets[:3], meets[3:6], 0.01, 0.02), ob(9, P, np.zeros(3), active=False)]
    rows, left_out = select(obstacles, x0, None, nmpc, mpc)
    assert left_out == 1 and rows.shape == (2, 7)                         # the inactive one is no candidate
    np.testing.assert_allclose(rows[0, :6], meets[:6])                    # nearest first
    np.testing.assert_allclose(rows[1, :6], behind[:6])
    assert rows[0, 6] == pytest.approx(2.0 * (0.01 + 0.02 * 1.0), abs=0.02 * 2 * nmpc.Ts)
    huge = [ob(0, meets[:3], meets[3:6], 0.2, 0.0)]
    assert select(huge, x0, None, nmpc, mpc)[0][0, 6] == pytest.approx(0.1)   # capped


def test_the_mpc_core_sends_the_rows_and_counts_what_it_leaves_out():
    nmpc = NmpcConfig(max_obstacles=1)
    core = MpcCore(MpcConfig(), nmpc, MODEL)
    n = nmpc.horizon + 20
    core.on_reference(ReferenceInput(1.0, nmpc.Ts, np.tile(P, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))))
    core.on_state(StateInput(np.r_[P, np.zeros(5)], 0.07, 0.97, 1.0, 1.0, True, "rollout"))
    a = thrown_at(P, P + [1.0, 0, 0], 0.5)
    b = a.copy()
    b[4] = math.inf                                                       # a broken estimate
    assert core.on_obstacles(ObstacleSet(1.0, (ob(0, a[:3], a[3:6], 0.005, 0.01), ob(1, b[:3], b[3:6]),
                                               ob(2, a[:3] + [0, 2, 0], a[3:6]))), 1.0)
    assert core.counters["obstacle_invalid"] == 1
    req, _ = core.prepare(1.01)
    assert req.obstacles.shape == (1, 7) and np.allclose(req.obstacles[0, :6], a[:6])
    assert 0.0 < req.obstacles[0, 6] < 0.1 and core.counters["obstacles_over_capacity"] == 1
    assert core.on_obstacles(ObstacleSet(1.02, (ob(0, a[:3], a[3:6], active=False),)), 1.02)
    req, _ = core.prepare(1.03)
    assert req.obstacles is None and core.counters["obstacle_absent"] == 1
