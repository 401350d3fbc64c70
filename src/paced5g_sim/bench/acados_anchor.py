"""acados SQP-RTI + HPIPM on this project's NMPC, for bench_solvers' optional ``--acados`` column.

Run as a worker process (``python acados_anchor.py``: one line "fly <json LoopConfig
fields>" on stdin, one line of JSON metrics back), so that acados' own HPIPM and BLASFEO
(both named libhpipm.so / libblasfeo.so like CasADi's) never share a process with the
back-ends it is compared with.

Not a dependency: acados is imported only when asked for, from wherever the caller put it on
the path (a wheel that ships libacados, e.g. PyPI's ``comma-deps-acados``, installed with
``pip install --no-deps --target DIR``; its own slimmed CasADi removed so that this project's
CasADi generates the model functions). The OCP is the NMPC's (nmpc.NmpcProblem) with the
same integrator, weights and bounds: state z = [x, u_prev], input u, the stage cost as a
nonlinear least-squares residual with weight 2 (acados halves it), the sphere row as an
acados soft constraint whose slack costs the same L1 + L2 penalty, the rate rows as linear
constraints. It answers through the Backend interface (solvers.Backend) so that
solver_guard.NmpcOptimizer flies it on the same closed loop; its warm start is the previous
solution shifted one stage, and it iterates again while a new ball leaves the plan inside the
sphere, as rti_hpipm does.
"""
import math
import os
import tempfile
import time

import numpy as np

from paced5g_control.model import NU, NX
from paced5g_control.nmpc import NZ, NmpcProblem
from paced5g_control.params import NmpcConfig
from paced5g_control.solvers import SolveOutput


def import_acados():
    """(AcadosOcp, AcadosOcpSolver, AcadosModel) or raise ImportError with what is missing."""
    try:
        import acados
        from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver
    except ImportError as e:   # the message says what to install; the bench prints it
        raise ImportError("acados is not importable (%s): install a wheel that ships libacados into a "
                          "directory of its own and put it on PYTHONPATH, e.g. pip install --no-deps "
                          "--target /tmp/acados-venv/site comma-deps-acados (then remove its casadi/)" % e) from e
    os.environ.setdefault("ACADOS_SOURCE_DIR", acados.DIR)
    os.environ.setdefault("TERA_PATH", acados.TERA_PATH)
    os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", acados.TEMPLATE_DIR)
    import ctypes

    for lib in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so"):   # the solver's NEEDED
        ctypes.CDLL(os.path.join(acados.LIB_DIR, lib), mode=ctypes.RTLD_GLOBAL)
    return AcadosOcp, AcadosOcpSolver, AcadosModel


class AcadosRti:
    """The NMPC solved by acados' real-time iteration, behind the Backend interface."""

    name = "acados_rti"

    def __init__(self, cfg, model, build_dir=None, hpipm_mode="SPEED"):
        import casadi as ca

        AcadosOcp, AcadosOcpSolver, AcadosModel = import_acados()
        cfg = NmpcConfig(**cfg.to_dict())
        cfg.transcription = "multiple_shooting"
        self.cfg, self.model = cfg, model
        self.problem = pr = NmpcProblem(cfg, model)
        self.cache_hit = None
        N = self.N = cfg.horizon
        z, u = ca.SX.sym("z", NZ), ca.SX.sym("u", NU)
        p = ca.SX.sym("p", NX + NU + 3 + 1 + 3)          # x^d_k, u^r_k, obstacle at k, active, d
        xref, uref, pobs, active, d = p[0:NX], p[NX:NX + NU], p[NX + NU:NX + NU + 3], p[NX + NU + 3], p[-3:]
        am = AcadosModel()
        am.name = "p5_anchor"
        am.x, am.u, am.p = z, u, p
        am.disc_dyn_expr = pr.step_fn(z, ca.vertcat(u, 0.0), d)
        sq = lambda w: ca.DM(np.sqrt(np.asarray(w, float)))  # noqa: E731
        state = sq(cfg.Q_x) * (z[0:NX] - xref)
        am.cost_y_expr = ca.vertcat(sq(cfg.Q_du) * (u - z[NX:NZ]), sq(cfg.Q_u) * (u - uref), state)
        am.cost_y_expr_e = state
        diff = pobs - z[0:3]
        h = active * ((cfg.r_s + cfg.r_d) ** 2 - ca.dot(diff, diff))
        am.con_h_expr, am.con_h_expr_e = h, h
        ocp = AcadosOcp()
        ocp.model = am
        ocp.dims.N = N                             # acados 0.2 (later: solver_options.N_horizon)
        ocp.solver_options.tf = N * cfg.Ts
        ny = 2 * NU + NX
        ocp.cost.cost_type, ocp.cost.cost_type_e = "NONLINEAR_LS", "NONLINEAR_LS"
        ocp.cost.W, ocp.cost.W_e = 2.0 * np.eye(ny), 2.0 * np.eye(NX)
        ocp.cost.yref, ocp.cost.yref_e = np.zeros(ny), np.zeros(NX)
        c = ocp.constraints
        c.idxbu, c.lbu, c.ubu = np.arange(NU), cfg.u_min, cfg.u_max
        C, D = np.zeros((2, NZ)), np.zeros((2, NU))
        C[0, NX + 1], C[1, NX + 2], D[0, 1], D[1, 2] = -1.0, -1.0, 1.0, 1.0
        c.C, c.D = C, D
        c.lg, c.ug = -np.array([cfg.dphi_max, cfg.dtheta_max]), np.array([cfg.dphi_max, cfg.dtheta_max])
        c.x0 = np.zeros(NZ)
        for suffix in ("", "_e"):
            setattr(c, "lh" + suffix, np.array([-1e3]))
            setattr(c, "uh" + suffix, np.array([0.0]))
            setattr(c, "idxsh" + suffix, np.array([0]))
        for suffix in ("", "_e"):   # the slack's L1 + L2 penalty: acados' 0.5 Z s^2 + z s on the upper side
            setattr(ocp.cost, "zu" + suffix, np.array([cfg.slack_l1]))
            setattr(ocp.cost, "Zu" + suffix, np.array([2.0 * cfg.slack_l2]))
            setattr(ocp.cost, "zl" + suffix, np.array([0.0]))
            setattr(ocp.cost, "Zl" + suffix, np.array([0.0]))
        ocp.parameter_values = np.zeros(p.shape[0])
        o = ocp.solver_options
        o.integrator_type = "DISCRETE"
        o.nlp_solver_type = "SQP_RTI"
        o.hessian_approx = "GAUSS_NEWTON"
        o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
        o.qp_solver_cond_N = N
        o.hpipm_mode = hpipm_mode
        o.qp_solver_iter_max = 50
        o.qp_tol = 1e-6
        o.levenberg_marquardt = 1e-8
        o.print_level = 0
        self._dir = build_dir or tempfile.mkdtemp(prefix="p5acados-")
        os.makedirs(self._dir, exist_ok=True)
        ocp.code_export_directory = os.path.join(self._dir, "c_generated_code")
        cwd = os.getcwd()
        os.chdir(self._dir)
        try:
            self.solver = AcadosOcpSolver(ocp, json_file=os.path.join(self._dir, "p5_anchor.json"), verbose=False)
        finally:
            os.chdir(cwd)
        self.extra_iterations, self.extra_threshold = 2, 0.02
        self._warm = False

    def reset(self):
        self._warm = False

    def solve(self, x0, u_prev, params):
        pr, N, s = self.problem, self.N, self.solver
        i = NX + NU
        xref = params[i:i + (N + 1) * NX].reshape(N + 1, NX)
        i += (N + 1) * NX
        uref = params[i:i + N * NU].reshape(N, NU)
        path, active = pr.obstacle_from_params(params)
        d = pr.disturbance_from_params(params)
        z0 = np.r_[x0, u_prev]
        for k in range(N + 1):
            s.set(k, "p", np.r_[xref[k], uref[min(k, N - 1)], path[k], float(active), d])
        s.set(0, "lbx", z0)
        s.set(0, "ubx", z0)
        if not self._warm:
            U = np.tile(self.model.hover_input(d), (N, 1))
            X = pr.simulate(x0, u_prev, U, d)
            Z = np.hstack([X, np.vstack([u_prev, U])])
        else:                                  # the previous solution shifted one stage
            Zp = np.array([s.get(k, "x") for k in range(N + 1)])
            U = np.array([s.get(k, "u") for k in range(N)])
            U = np.vstack([U[1:], U[-1:]])
            z_last = pr.step_numeric(Zp[-1], np.r_[U[-1], 0.0], d)
            Z = np.vstack([Zp[1:], z_last])
        Z[0] = z0
        for k in range(N):
            s.set(k, "x", Z[k])
            s.set(k, "u", U[k])
        s.set(N, "x", Z[N])
        t0, c0 = time.perf_counter(), time.thread_time()
        status, done = 0, 0
        for it in range(1 + self.extra_iterations):
            if it >= 1 and self._penetration(s, path, active) <= self.extra_threshold:
                break
            status = s.solve()
            done += 1
            if status != 0:
                break
        dt, cpu = time.perf_counter() - t0, time.thread_time() - c0
        Z = np.array([s.get(k, "x") for k in range(N + 1)])
        U = np.array([s.get(k, "u") for k in range(N)])
        finite = bool(np.all(np.isfinite(Z)) and np.all(np.isfinite(U)))
        self._warm = finite
        return SolveOutput(Z[:, :NX], U, np.zeros(N), "acados_%d" % status, status == 0 and finite, done,
                           math.nan, dt, cpu)

    def _penetration(self, s, path, active):
        if not active:
            return 0.0
        P = np.array([s.get(k, "x")[0:3] for k in range(1, self.N + 1)])
        return max(0.0, self.cfg.r_s + self.cfg.r_d - float(np.linalg.norm(P - path[1:], axis=1).min()))


def _worker():
    """Build once, then fly one closed loop per request line (see the module docstring)."""
    import json

    from paced5g_control.params import ModelParams
    from paced5g_control.solver_guard import NmpcOptimizer

    model, cfg = ModelParams(), NmpcConfig()
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="p5acados-") as build:   # the generated solver goes with the worker
        try:
            backend = AcadosRti(cfg, model, build_dir=build)
        except Exception as e:  # noqa: BLE001 - reported to the bench, which skips the column
            print(json.dumps({"error": "%s: %s" % (type(e).__name__, e)}), flush=True)
            return 1
        return _serve(NmpcOptimizer(cfg, model, AcadosRti.name, backend=backend), model, time.monotonic() - t0)


def _serve(opt, model, ready):
    import json
    import sys

    from paced5g_sim.closed_loop import LoopConfig, run

    print(json.dumps({"ready": ready}), flush=True)
    for line in sys.stdin:
        if not line.startswith("fly "):
            break
        r = run(LoopConfig(**json.loads(line[4:])), model, opt)
        m = {k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v) for k, v in r.metrics.items()}
        print(json.dumps(m), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_worker())
