"""HPIPM called directly on the stage-wise QP: the step it returns is the full-space QP's."""
import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from paced5g_control.hpipm_ocp import OcpQp, StageLayout  # noqa: E402
from paced5g_control.nmpc import NmpcProblem, obstacle_path  # noqa: E402
from paced5g_control.params import ModelParams, NmpcConfig  # noqa: E402
from paced5g_control.solvers import make_solver  # noqa: E402

MODEL = ModelParams()


def linearisation(n=10, ball=(0.3, 1.0, 0.8)):
    """A first RTI step from the hover guess with a ball right beside the drone, and the same
    QP in full space (every variable, the fixed z_0 as lb = ub) solved by CasADi's qrqp."""
    cfg = NmpcConfig(horizon=n)
    b = make_solver("rti_hpipm", cfg, MODEL, {"iterations": 1, "extra_iterations": 0})
    pr = b.problem
    x0 = np.array([0.1, 0.9, 0.7, 0.2, 0.0, 0.0, 0.05, 0.0])
    u_prev = MODEL.hover_input()
    ref = np.tile([0.0, 1.0, 0.8, 0, 0, 0, 0, 0], (n + 1, 1))
    p = pr.pack_params(x0, u_prev, ref, np.tile(u_prev, (n, 1)), obstacle_path(ball, [0, 0, 0], cfg), True)
    lbw, ubw = pr.bounds(x0, u_prev)
    w0 = np.clip(pr.guess(x0, u_prev), lbw, ubw)
    J = ca.jacobian(pr.residual, pr.w)
    H = 2 * ca.mtimes(J.T, J) + b.regularisation * ca.SX.eye(pr.nw)
    g = 2 * ca.mtimes(J.T, pr.residual) + ca.gradient(pr.f_lin, pr.w)
    A = ca.jacobian(pr.g, pr.w)
    Hn, gn, An, gv = ca.Function("full", [pr.w, pr.P], [H, g, A, pr.g])(w0, p)
    gv = np.asarray(gv).reshape(-1)
    qp = ca.conic("full", "qrqp", {"h": Hn.sparsity(), "a": An.sparsity()}, {"print_iter": False, "print_header": False})
    dw = np.asarray(qp(h=Hn, g=gn, a=An, lba=pr.lbg - gv, uba=pr.ubg - gv, lbx=lbw - w0, ubx=ubw - w0)["x"]).reshape(-1)
    return b, w0, p, lbw, ubw, dw


def test_the_stage_wise_step_is_the_full_space_qp_step():
    b, w0, p, lbw, ubw, dw_ref = linearisation()
    w, status, success, iters, cost = b._solve(w0, p, lbw, ubw)
    assert success and status == "rti_qp_0" and iters == 1 and np.isfinite(cost)
    assert np.abs(dw_ref).max() > 0.1                            # a real step, the ball pushes the plan away
    np.testing.assert_allclose(w - w0, dw_ref, atol=1e-6)
    np.testing.assert_array_equal(w[:11], w0[:11])              # the fixed z_0 does not move
    pr = b.problem
    Z, U, S = pr.split(w)
    assert np.all(U >= pr.cfg.u_min - 1e-9) and np.all(U <= pr.cfg.u_max + 1e-9) and np.all(S >= -1e-9)


def test_every_mode_solves_to_the_same_step():
    """The modes differ in cost, not in the answer, within their residual tolerances; the
    absolute form without a corrector is the exception the shipped options avoid (it stops
    at a small duality measure with the stationarity still off)."""
    b, w0, p, lbw, ubw, dw_ref = linearisation()
    b._w_in[:], b._p_in[:] = w0, p
    b._eval_qp()
    b._mask_slots(b.problem.obstacles_from_params(p)[1])   # the empty obstacle slots out, as _solve does
    st, masks = b.stages, b._qp.masks
    errs = {}
    for mode, pc in (("speed", 0), ("speed", 1), ("balance", 1), ("robust", 1), ("speed_abs", 0)):
        q = OcpQp(st.layout, {"mode": mode, "pred_corr": pc, "iter_max": 50, "res_g_max": 1e-6, "res_b_max": 1e-6,
                              "res_d_max": 1e-6, "res_m_max": 1e-6}, masks)
        q.data[:] = b._qp.data
        code, _ = q.solve()
        dw = np.zeros_like(w0)
        dw[st.iv], dw[st.iz] = q.u, q.x
        errs[(mode, pc)] = (code, np.abs(dw - dw_ref).max())
    for key in (("speed", 0), ("speed", 1), ("balance", 1), ("robust", 1)):
        assert errs[key][0] == 0 and errs[key][1] < 1e-5, (key, errs[key])
    assert errs[("speed_abs", 0)][1] > 1e-3          # documented: why it is not the default


def test_bad_options_are_errors_not_an_exit():
    layout = StageLayout([0, 2, 2], [1, 1, 0], [1, 1, 0])
    with pytest.raises(ValueError, match="unknown hpipm option 'iter_maxx'"):
        OcpQp(layout, {"iter_maxx": 3})
    with pytest.raises(ValueError, match="mode"):
        OcpQp(layout, {"mode": "fastest"})
    with pytest.raises(ValueError, match="mask lbu needs 2 entries"):
        OcpQp(layout, {}, {"lbu": [1.0]})


def test_a_small_ocp_by_hand():
    """x1 = x0 + u0 with x0 fixed at 1 (eliminated), min u0^2 + x1^2 s.t. u0 >= -0.2 (upper
    bound absent): unconstrained u0 = -0.5 is cut at the bound."""
    layout = StageLayout([0, 1], [1, 0], [0, 0])
    q = OcpQp(layout, {"mode": "speed"}, {"ubu": [0.0]})
    v = lambda k, f: layout.view(q.data, k, f)  # noqa: E731
    v(0, "B")[:] = 1.0
    v(0, "b")[:] = 1.0                    # x1 = u0 + x0
    v(0, "R")[:] = 2.0
    v(1, "Q")[:] = 2.0
    v(0, "lbu")[:], v(0, "ubu")[:] = -0.2, 1e8
    code, _ = q.solve()
    assert code == 0
    np.testing.assert_allclose(q.u, [-0.2], atol=1e-6)
    np.testing.assert_allclose(q.x, [0.8], atol=1e-6)
    v(0, "lbu")[:] = -1.0                 # the bound no longer binds: the unconstrained optimum
    q.solve()
    np.testing.assert_allclose(q.u, [-0.5], atol=1e-6)


def test_shift_moves_every_stage_and_integrates_the_last():
    cfg = NmpcConfig(horizon=6)
    pr = NmpcProblem(cfg, MODEL)
    rng = np.random.default_rng(3)
    w = rng.normal(size=pr.nw)
    x0, u_prev, d = rng.normal(size=8), rng.normal(size=3), rng.normal(size=3)
    Z, U, S = pr.split(w)
    got_Z, got_U, got_S = pr.split(pr.shift(w, x0, u_prev, d))
    np.testing.assert_array_equal(got_U, np.vstack([U[1:], U[-1:]]))
    np.testing.assert_array_equal(got_S, np.r_[S[1:], S[-1]])
    np.testing.assert_array_equal(got_Z[1:-1], Z[2:])
    np.testing.assert_array_equal(got_Z[0], np.r_[x0, u_prev])
    z_last = np.asarray(pr.step_fn(Z[-1], np.r_[U[-1], 0.0], d)).reshape(-1)
    np.testing.assert_allclose(got_Z[-1], z_last, atol=1e-14)
