"""NMPC solver back-ends, all through CasADi, selectable by name (ROS-free).

- ``rti_hpipm`` (default): Gauss-Newton real-time iteration. Each call linearises the
  multiple-shooting NLP at the shifted previous solution and solves one structured QP with
  HPIPM (Riccati-based interior point). The cost is a sum of squares, so J_r' J_r is a positive
  semidefinite Hessian without second derivatives or convexification (the exact Lagrangian
  Hessian is indefinite near the obstacle: the sphere constraint is concave in p).
  ``iterations`` > 1 makes it a full Gauss-Newton SQP.
- ``ipopt``: interior point on the same NLP with the exact Hessian, warm-started (primal and
  dual). The reference solution the benchmarks compare against.
- ``panoc``: the paper's algorithm, PANOC inside an augmented Lagrangian (CasADi's ``alpaqa``
  plugin), on the single-shooting transcription: box bounds on the inputs and slacks are
  projected, the rate and sphere constraints go through the ALM.

Code generation (``codegen: true``): the functions a back-end evaluates are generated as C,
compiled once and cached by solver_cache.SolverCache; otherwise CasADi's SX virtual machine
evaluates them (no compiler needed: what the unit tests use). PANOC is never code-generated:
the alpaqa plugin differentiates its problem again at construction and cannot take an external
library, and its single-shooting graphs are too large to compile quickly.
"""
import math
import time
from dataclasses import dataclass

import numpy as np

from paced5g_control.hpipm_ocp import BIG, OcpQp, StageLayout
from paced5g_control.model import NU, NX
from paced5g_control.nmpc import NV, NZ, NmpcProblem, sphere_clearance
from paced5g_control.params import SOLVER_OPTIONS, NmpcConfig, typed
from paced5g_control.solver_cache import NativeFunction, SolverCache


@dataclass
class SolveOutput:
    """What a back-end returns: the planned trajectory and how the solve went."""

    X: np.ndarray          # (N+1, 8) predicted states, X[0] = x0
    U: np.ndarray          # (N, 3) planned inputs, U[0] is the command to apply
    S: np.ndarray          # (N,) obstacle slacks [m^2]
    status: str
    success: bool
    iterations: int
    cost: float
    solve_time: float      # wall time of the call [s]
    cpu_time: float = 0.0  # CPU time of the calling thread during the call [s] (wall minus waiting)


class Backend:
    """Common warm-start bookkeeping. Subclasses implement ``_solve``."""

    name = "base"
    transcription = "multiple_shooting"

    def __init__(self, cfg, model, options=None, cache=None):
        cfg = NmpcConfig(**cfg.to_dict())
        cfg.transcription = self.transcription
        self.problem = NmpcProblem(cfg, model)
        self.cfg, self.model = cfg, model
        self.opts = typed(SOLVER_OPTIONS[self.name], options)   # unknown keys are an error
        self.codegen = bool(getattr(self.opts, "codegen", False))
        self.cache = cache if cache is not None else SolverCache()
        self.cache_hit = None
        self._w = None
        self._lam_g = None
        self._lam_x = None

    def description(self):
        """Everything the compiled code depends on (for the cache key): the whole problem, every
        model parameter, the options that enter the generated code. Run-time solver settings
        (tolerances, iteration limits) are left out: changing them needs no recompilation."""
        return {"solver": self.name, "nmpc": self.cfg.to_dict(), "model": vars(self.model),
                "options": self.codegen_options(), "formulation": 3}   # 2: the bias d; 3: K obstacles

    def codegen_options(self):
        """The effective values of the options that enter the generated code."""
        return {}

    def reset(self):
        """Forget the warm start (e.g. after a jump of the reference or the state)."""
        self._w = self._lam_g = self._lam_x = None

    def solve(self, x0, u_prev, params):
        """One solve from x0 with the previous input u_prev; params from problem.pack_params."""
        pr = self.problem
        d = pr.disturbance_from_params(params)
        w0 = pr.guess(x0, u_prev, d=d) if self._w is None else pr.shift(self._w, x0, u_prev, d)
        lbw, ubw = pr.bounds(x0, u_prev)
        w0 = np.minimum(np.maximum(w0, lbw), ubw)
        t0, c0 = time.perf_counter(), time.thread_time()
        w, status, success, iters, cost = self._solve(w0, params, lbw, ubw)
        dt, cpu = time.perf_counter() - t0, time.thread_time() - c0
        w = np.asarray(w, dtype=float).reshape(-1)
        finite = bool(np.all(np.isfinite(w)))
        if finite:
            self._w = w          # warm start even after a "failure": the iterate is still usable
        else:
            self.reset()
            w = w0
            success = False
            status = "non_finite:" + status
        X, U, S = pr.trajectory(w, x0, u_prev, d)
        return SolveOutput(X, U, S, status, bool(success), int(iters), float(cost), dt, cpu)

    def _solve(self, w0, params, lbw, ubw):  # pragma: no cover - abstract
        raise NotImplementedError


class RtiHpipm(Backend):
    """Gauss-Newton SQP with HPIPM; one iteration per call by default (real-time iteration).

    An iteration is two native calls on persistent buffers: the generated QP data function
    writes every stage's blocks straight into HPIPM's input buffer (hpipm_ocp.StageLayout), and
    HPIPM, set up once, solves the stage-wise QP (hpipm_ocp.OcpQp). The fixed initial
    augmented state is eliminated (the iterate holds it exactly, so its step is zero) and only
    the bounds that exist enter the IPM (inputs, slack >= 0, the one-sided sphere row, the rate
    rows); the QP is the one the full-space formulation has, solved in fewer operations.
    Not re-entrant (the buffers are the object's): the optimizer node runs one solve at a time.
    """

    name = "rti_hpipm"

    def __init__(self, cfg, model, options=None, cache=None):
        super().__init__(cfg, model, options, cache)
        import casadi as ca

        o = self.opts
        self.regularisation, self.iterations = o.regularisation, o.iterations
        # a linearisation far from the new solution (a ball just thrown, a jump of the state)
        # leaves the first iterate deep in the sphere: iterate again while it is
        self.extra_iterations, self.extra_threshold = o.extra_iterations, o.extra_iterations_threshold
        pr = self.problem
        if not pr.ms:
            raise ValueError("rti_hpipm needs the multiple-shooting transcription")
        J = ca.jacobian(pr.residual, pr.w)
        H = 2.0 * ca.mtimes(J.T, J) + self.regularisation * ca.SX.eye(pr.nw)
        grad = 2.0 * ca.mtimes(J.T, pr.residual) + ca.gradient(pr.f_lin, pr.w)
        A = ca.jacobian(pr.g, pr.w)
        self.stages = QpStages(pr, H, A)
        data = self.stages.data_expression(ca, H, grad, A, pr.g)
        qp_fn = ca.Function("p5_rti_qp", [pr.w, pr.P], [data, pr.f])
        z, v, d = ca.SX.sym("z", pr.step_fn.size1_in(0)), ca.SX.sym("v", pr.step_fn.size1_in(1)), ca.SX.sym("d", 3)
        step_fn = ca.Function("p5_rti_step", [z, v, d], [pr.step_fn(z, v, d)])
        # "speed": HPIPM's relative form, which checks every residual before it stops; the
        # absolute form ("speed_abs") stopped on its duality measure alone and returned steps
        # off by up to 2.6e-3 (the replayed bench flight, against a 1e-10 solve) as success.
        # With the Mehrotra corrector and mu0 = 1 (the default 10 starts far from this
        # problem's scale): IPM iterations p50 3 / p99 8 / max 9 against 4 / 15 / 18 without
        # the corrector, steps within 3.7e-6. Residual tolerances 1e-6: a real-time
        # iteration's QP need not be solved more exactly than its linearisation is good.
        hpipm = {"mode": "speed", "iter_max": 50, "mu0": 1.0, "res_g_max": 1e-6, "res_b_max": 1e-6,
                 "res_d_max": 1e-6, "res_m_max": 1e-6, "pred_corr": 1}
        hpipm.update(self.opts.hpipm)
        self._qp = OcpQp(self.stages.layout, hpipm, self.stages.masks)
        self._active = np.ones(pr.K, bool)    # the slots whose sphere rows are in the IPM now
        self._w_in, self._p_in, self._f_out = np.zeros(pr.nw), np.zeros(pr.np_), np.zeros(1)
        self._step_io = [np.zeros(z.shape[0]), np.zeros(v.shape[0]), np.zeros(3), np.zeros(z.shape[0])]
        if self.codegen:
            path = self._compiled([qp_fn, step_fn])
            self._eval_qp = NativeFunction(path, "p5_rti_qp", [self._w_in, self._p_in], [self._qp.data, self._f_out])
            self._eval_step = NativeFunction(path, "p5_rti_step", self._step_io[:3], self._step_io[3:])
            pr.step_numeric = self._native_step
        else:
            self._eval_qp = lambda: self._interpreted(qp_fn)

    def codegen_options(self):
        return {"regularisation": self.regularisation}

    def _compiled(self, functions):
        import casadi as ca

        cg_opts = {"with_header": False}

        def generate(path):
            cg = ca.CodeGenerator(path.rsplit("/", 1)[-1], cg_opts)
            for f in functions:
                cg.add(f)
            cg.generate(path.rsplit("/", 1)[0] + "/")

        # keyed on what the C is generated from: a cache hit skips the ~1 s code generation
        source = "\0".join([repr(sorted(cg_opts.items()))] + [f.serialize() for f in functions]).encode()
        path, _, self.cache_hit = self.cache.library(self.name, generate, self.description(), source)
        return path

    def _interpreted(self, qp_fn):
        """The QP data through CasADi's SX VM into the same buffers as the compiled code."""
        data, f = qp_fn(self._w_in, self._p_in)
        self._qp.data[:] = np.asarray(data).reshape(-1)
        self._f_out[0] = float(f)

    def _native_step(self, z, v, d):
        zi, vi, di, out = self._step_io
        zi[:], vi[:], di[:] = z, v, d
        self._eval_step()
        return out.copy()

    def _penetration(self, w, params):
        """Worst penetration of the obstacles' spheres [m] along the iterate's path (0 without one)."""
        pr = self.problem
        paths, active, extra = pr.obstacles_from_params(params)
        if not np.any(active):
            return 0.0
        Z, _, _ = pr.split(w)
        return sphere_clearance(Z, paths, active, pr.radii(extra))[0]

    def _mask_slots(self, active):
        """Only the occupied slots' sphere rows in the IPM: an empty slot's rows are masked out
        (HPIPM then leaves them out of every iteration and of its duality measure), so K slots
        with one obstacle solve the one-obstacle QP. Re-set only when the occupancy changes."""
        if np.array_equal(active, self._active):
            return
        st = self.stages
        ug = st.masks["ug"].reshape(self.problem.N, st.ngs).copy()
        ug[:, :self.problem.K] = active[None, :]
        self._qp.set_mask("ug", ug.reshape(-1))
        self._active = active.copy()

    def _solve(self, w0, params, lbw, ubw):
        """Gauss-Newton steps from w0. The bounds are the problem's own (constant for the inputs
        and slacks, in the generated data; z_0 fixed, which w0 already holds)."""
        w, qp, st = self._w_in, self._qp, self.stages
        w[:] = w0
        self._p_in[:] = params
        self._mask_slots(self.problem.obstacles_from_params(params)[1])
        status, success, cost = "not_run", False, math.nan
        done = 0
        for it in range(self.iterations + self.extra_iterations):
            if it >= self.iterations and self._penetration(w, params) <= self.extra_threshold:
                break
            self._eval_qp()
            cost = float(self._f_out[0])
            code, _ = qp.solve()
            success = code == 0
            status = str(code)
            done += 1
            if not success:
                break
            w[st.iv] += qp.u
            w[st.iz] += qp.x
        status = ("rti_qp_" if done == 1 else "sqp%d_qp_" % done) + status
        return w.copy(), status, success, done, cost


def ca_dm(expr):
    """A constant CasADi expression as a dense numpy array."""
    import casadi as ca

    return np.asarray(ca.DM(ca.densify(expr)))


class QpStages:
    """The multiple-shooting QP's stage structure, for HPIPM: stage k's inputs are v_k = [u_k,
    s_k], its states z_k (none at k = 0: z_0 is fixed and eliminated), its general constraints
    the stage rows (K spheres, roll rate, pitch rate), its dynamics the gap rows. Checks that
    the Hessian and the Jacobian have exactly that structure (no coupling across stages) and
    builds the symbolic data vector in :class:`hpipm_ocp.StageLayout`'s order."""

    def __init__(self, pr, H, A):
        N, st, sg = pr.N, pr.stage, pr.stage_g
        self.pr, self.N = pr, N
        self.nz, self.nv, self.ngs = nz, nv, ngs = NZ, NV, sg - NZ
        self.z = [(k * st, k * st + nz) for k in range(N)] + [(N * st, N * st + nz)]
        self.v = [(k * st + nz, (k + 1) * st) for k in range(N)]
        self.gap = [(k * sg, k * sg + nz) for k in range(N)]
        self.con = [(k * sg + nz, (k + 1) * sg) for k in range(N)]
        self._check(pr, H, A)
        self.layout = StageLayout([0] + [nz] * N, [nv] * N + [0], [ngs] * N + [0])
        self.iv = np.concatenate([np.arange(*r) for r in self.v])
        self.iz = np.concatenate([np.arange(*r) for r in self.z[1:]])
        lo, hi = pr._lbw[self.iv], pr._ubw[self.iv]
        glo = np.concatenate([pr.lbg[a:b] for a, b in self.con])
        ghi = np.concatenate([pr.ubg[a:b] for a, b in self.con])
        self.masks = {"lbu": np.isfinite(lo) * 1.0, "ubu": np.isfinite(hi) * 1.0,
                      "lg": np.isfinite(glo) * 1.0, "ug": np.isfinite(ghi) * 1.0}
        self.bounds = [np.where(np.isfinite(b), b, s * BIG) for b, s in ((lo, -1), (hi, 1), (glo, -1), (ghi, 1))]

    def _stage_of(self, index):
        return np.minimum(index // self.pr.stage, self.N)

    def _check(self, pr, H, A):
        hs, As = H.sparsity(), A.sparsity()
        rows, cols = np.array(hs.get_triplet())
        if np.any(self._stage_of(rows) != self._stage_of(cols)):
            raise ValueError("the Gauss-Newton Hessian couples stages: not an OCP structure")
        rows, cols = np.array(As.get_triplet())
        k_row = rows // pr.stage_g
        gap = (rows % pr.stage_g) < self.nz
        k_col = self._stage_of(cols)
        next_z = (k_col == k_row + 1) & ((cols - k_col * pr.stage) < self.nz) & gap
        if np.any((k_col != k_row) & ~next_z):
            raise ValueError("a constraint couples stages beyond the dynamics: not an OCP structure")
        for k in range(self.N):     # HPIPM's dynamics are z_{k+1} = A z_k + B v_k + b: -I on z_{k+1}
            (r0, r1), (c0, c1) = self.gap[k], self.z[k + 1]
            if not (A[r0:r1, c0:c1].is_constant() and np.array_equal(np.asarray(ca_dm(A[r0:r1, c0:c1])),
                                                                     -np.eye(self.nz))):
                raise ValueError("stage %d: the gap rows are not z_next_pred - z_next" % k)
        iz = np.concatenate([np.arange(*r) for r in self.z])
        if np.any(np.isfinite(pr._lbw[iz])) or np.any(np.isfinite(pr._ubw[iz])):
            raise ValueError("state bounds other than the fixed z_0 are not supported")

    def data_expression(self, ca, H, grad, A, g):
        """The flat symbolic data vector (w, p) -> HPIPM's blocks, stage by stage."""
        N, L = self.N, self.layout
        lo, hi, glo, ghi = self.bounds
        w = self.pr.w
        parts = []
        for k in range(N + 1):
            z = self.z[k] if k > 0 else (self.z[0][0], self.z[0][0])     # stage 0: no states
            v = self.v[k] if k < N else (0, 0)
            blk = {}
            if k < N:
                gp, cn = self.gap[k], self.con[k]
                blk["B"], blk["A"], blk["b"] = A[gp[0]:gp[1], v[0]:v[1]], A[gp[0]:gp[1], z[0]:z[1]], g[gp[0]:gp[1]]
                blk["D"], blk["C"] = A[cn[0]:cn[1], v[0]:v[1]], A[cn[0]:cn[1], z[0]:z[1]]
                i = slice(k * self.ngs, (k + 1) * self.ngs)
                blk["lg"], blk["ug"] = ca.DM(glo[i]) - g[cn[0]:cn[1]], ca.DM(ghi[i]) - g[cn[0]:cn[1]]
                j = slice(k * self.nv, (k + 1) * self.nv)
                blk["lbu"], blk["ubu"] = ca.DM(lo[j]) - w[v[0]:v[1]], ca.DM(hi[j]) - w[v[0]:v[1]]
            blk["R"], blk["S"], blk["Q"] = H[v[0]:v[1], v[0]:v[1]], H[v[0]:v[1], z[0]:z[1]], H[z[0]:z[1], z[0]:z[1]]
            blk["r"], blk["q"] = grad[v[0]:v[1]], grad[z[0]:z[1]]
            for f in L.FIELDS:
                _, r, c = L.blocks[k][f]
                if r * c:
                    e = ca.densify(blk[f]) if f in blk else None
                    if e is None or e.shape != (r, c):
                        raise ValueError("stage %d block %s: %s, expected %s" % (k, f, None if e is None else e.shape,
                                                                                  (r, c)))
                    parts.append(ca.vec(e))
        return ca.vertcat(*parts)


class _Nlpsol(Backend):
    """Shared by the nlpsol-based back-ends: build, optionally compile, warm-start with duals."""

    plugin = None

    def __init__(self, cfg, model, options=None, cache=None):
        super().__init__(cfg, model, options, cache)
        import casadi as ca

        pr = self.problem
        nlp = {"x": pr.w, "p": pr.P, "f": pr.f, "g": pr.g}
        opts = self._plugin_options()
        solver = ca.nlpsol("p5_" + self.name, self.plugin, nlp, opts)
        if self.codegen:
            path, _, self.cache_hit = self.cache.library(
                self.name, lambda p: self._generate(solver, p), self.description())
            solver = ca.nlpsol("p5_" + self.name, self.plugin, path, opts)
        self._solver = solver

    @staticmethod
    def _generate(solver, path):
        import os

        cwd = os.getcwd()
        os.chdir(os.path.dirname(path))
        try:
            solver.generate_dependencies(os.path.basename(path), {"with_header": False})
        finally:
            os.chdir(cwd)

    def _plugin_options(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def _solve(self, w0, params, lbw, ubw):
        pr = self.problem
        lbg, ubg = pr.constraint_bounds(params)      # an empty slot's sphere rows have no bound
        args = {"x0": w0, "p": params, "lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
            args["lam_x0"] = self._lam_x
        try:
            r = self._solver(**args)
        except RuntimeError as e:  # CasADi raises on an exception inside the solver
            return w0, "exception:%s" % str(e).splitlines()[-1][:80], False, 0, math.nan
        st = self._solver.stats()
        lam_g, lam_x = (np.asarray(r[k]).reshape(-1) for k in ("lam_g", "lam_x"))
        if np.all(np.isfinite(lam_g)) and np.all(np.isfinite(lam_x)):
            self._lam_g = self._shift_duals(lam_g, pr.stage_g)
            self._lam_x = self._shift_duals(lam_x, pr.stage)
        status = str(st.get("return_status", st.get("unified_return_status", "unknown")))
        iters = int(st.get("iter_count", st.get("n_call_nlp_grad_psi", 0)) or 0)
        return np.asarray(r["x"]).reshape(-1), status, bool(st.get("success", False)), iters, float(r["f"])

    def _shift_duals(self, lam, per_stage):
        """Multipliers advanced one stage like the primal warm start (last stage repeated)."""
        n = self.problem.N * per_stage
        body, tail = lam[:n].reshape(self.problem.N, per_stage), lam[n:]
        return np.concatenate([body[1:].reshape(-1), body[-1], tail])


class Ipopt(_Nlpsol):
    name = "ipopt"
    plugin = "ipopt"

    def _plugin_options(self):
        # adaptive barrier: 10-30 % faster warm-started in the closed loop than a fixed small
        # mu_init, and it still converges from a cold start (26 iterations on the unit tests' worst)
        ip = {"print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 100,
              "warm_start_init_point": "yes", "mu_strategy": "adaptive"}
        ip.update(self.opts.ipopt)
        return {"print_time": False, "ipopt": ip}


class Panoc(_Nlpsol):
    name = "panoc"
    plugin = "alpaqa"
    transcription = "single_shooting"

    def _plugin_options(self):
        al = {"alm": {"tolerance": 1e-4, "dual_tolerance": 1e-4, "max_iter": 50, "print_interval": 0,
                      "initial_penalty": 1e3},
              "panoc": {"max_iter": 500, "print_interval": 0},
              "lbfgs": {"memory": 20}}
        for k, v in self.opts.alpaqa.items():
            al.setdefault(k, {}).update(v)
        return {"print_time": False, "alpaqa": al}


SOLVERS = {"rti_hpipm": RtiHpipm, "ipopt": Ipopt, "panoc": Panoc}
DEFAULT_SOLVER = "rti_hpipm"


def make_solver(name, cfg, model, options=None, cache=None):
    """A back-end by name (see SOLVERS); ``options``: its mapping from config/optimizer.yaml or
    its typed set (params.SOLVER_OPTIONS)."""
    try:
        cls = SOLVERS[name]
    except KeyError:
        raise ValueError("solver must be one of %s, got %r" % (sorted(SOLVERS), name)) from None
    return cls(cfg, model, options, cache)


__all__ = ["SOLVERS", "DEFAULT_SOLVER", "SolveOutput", "make_solver", "NX", "NU"]
