"""The optimizer pod's logic: validate a request, solve, check the result (ROS-free).

The answer is an MpcResult (paced5g_control.contract). It is ``solved`` only when the request
was valid, the solver succeeded and its result is finite and inside the input bounds and the
roll/pitch rate bounds around the last applied command (within BOUND_TOL, then clipped onto
them); ``u`` is then the plan's first input. Otherwise ``solved`` is False and ``reason`` names
the cause. The optimizer holds no plan and sends no fallback: the MPC pod keeps the last solved
plan and falls back (contract.fallback_command) for these answers exactly as for a timeout or
a stale state, so that there is one fallback, kept by the one side that sees every step.
Every cause is counted.

Obstacles come as rows [p (3), v (3), r_extra] (at most ``max_obstacles``, in the MPC's order of
priority): a row that is not finite is dropped (``invalid_obstacle``), a negative margin is
taken as 0 (``invalid_obstacle_margin``), rows beyond K are dropped (``obstacles_over_capacity``);
a malformed obstacle never costs the solve of the others, and never a NaN in the solver.
"""
from collections import OrderedDict

import numpy as np

from paced5g_control.contract import MpcResult, clip_command
from paced5g_control.model import NU, NX
from paced5g_control.nmpc import obstacle_clearance, obstacle_paths, reference_states
from paced5g_control.solvers import DEFAULT_SOLVER, make_solver

BOUND_TOL = 1e-5   # solver results this close to a bound are clipped onto it, farther is a failure


class NmpcOptimizer:
    """A solver back-end behind request validation and result checks."""

    COUNTERS = ("requests", "optimal", "uncompensated", "unsolved", "solver_failure", "solver_non_finite",
                "solver_out_of_bounds", "solver_exception", "invalid_state", "invalid_reference",
                "invalid_obstacle", "obstacle_inactive", "over_budget", "invalid_disturbance",
                "invalid_obstacle_margin", "obstacles_over_capacity")

    def __init__(self, cfg, model, solver=DEFAULT_SOLVER, options=None, cache=None, backend=None):
        """``backend``: an object with solvers.Backend's interface (``problem``, ``solve``,
        ``reset``) to put behind the checks instead of ``make_solver(solver, ...)``, e.g. a
        benchmark's reference solver."""
        self.cfg, self.model = cfg, model
        self.solver_name = solver
        self.backend = backend if backend is not None else make_solver(solver, cfg, model, options, cache)
        self.problem = self.backend.problem
        self.counters = OrderedDict((k, 0) for k in self.COUNTERS)
        # the bounds as arrays once (NmpcConfig derives them through the thrust map per access)
        self._u_min, self._u_max, self._du_max = cfg.u_min, cfg.u_max, cfg.du_max

    def reset(self):
        """Forget the warm start and the counters (a new flight)."""
        self.backend.reset()
        self.counters = OrderedDict((k, 0) for k in self.COUNTERS)

    def _count(self, key, n=1):
        self.counters[key] = self.counters.get(key, 0) + n

    def _u_prev(self, u_prev, d=None):
        if u_prev is None or len(u_prev) != NU or not np.all(np.isfinite(u_prev)):
            return self.model.hover_input(d)
        return clip_command(np.asarray(u_prev, dtype=float), None, self.cfg)

    def _validate(self, req):
        """The reason a request cannot be solved, or ''."""
        n = self.cfg.horizon + 1
        x0 = np.asarray(req.x0, dtype=float).reshape(-1)
        if x0.shape != (NX,) or not np.all(np.isfinite(x0)):
            return "invalid_state"
        for a in (req.ref_pos, req.ref_vel, req.ref_acc):
            a = np.asarray(a, dtype=float)
            if a.shape != (n, 3) or not np.all(np.isfinite(a)):
                return "invalid_reference"
        return ""

    def _disturbance(self, req):
        """The request's d, or zeros (counted) when it is malformed: a bad bias must not cost
        the solve, and zero is the paper's model."""
        if req.disturbance is None:
            return np.zeros(3)
        d = np.asarray(req.disturbance, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            self._count("invalid_disturbance")
            return np.zeros(3)
        return d

    def _obstacles(self, req):
        """(paths (K, N+1, 3), active (K,), r_extra (K,)) of the request's valid rows."""
        rows = np.zeros((0, 7)) if req.obstacles is None else np.asarray(req.obstacles, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != 7:
            self._count("invalid_obstacle")          # not whole rows: nothing of it can be trusted
            rows = np.zeros((0, 7))
        finite = np.all(np.isfinite(rows), axis=1)
        if not np.all(finite):
            self._count("invalid_obstacle", int(np.sum(~finite)))
            rows = rows[finite]
        if np.any(rows[:, 6] < 0):
            self._count("invalid_obstacle_margin", int(np.sum(rows[:, 6] < 0)))
            rows = rows.copy()
            rows[:, 6] = np.maximum(rows[:, 6], 0.0)
        K = self.cfg.max_obstacles
        if len(rows) > K:
            self._count("obstacles_over_capacity", len(rows) - K)
        if not len(rows):
            self._count("obstacle_inactive")
        return obstacle_paths(rows[:K], self.cfg)

    def solve(self, req):
        """An MpcResult: solved with a safe ``u``, or not solved with the reason."""
        self._count("requests")
        d = self._disturbance(req)
        u_prev = self._u_prev(req.u_prev, d)
        reason = self._validate(req)
        if reason:
            return self._unsolved(reason, "invalid_request")
        obs, active, extra = self._obstacles(req)
        x_ref, u_ref = reference_states(req.ref_pos, req.ref_vel, req.ref_acc, self.model, self.cfg, d)
        x0 = np.asarray(req.x0, dtype=float).reshape(NX)
        params = self.problem.pack_params(x0, u_prev, x_ref, u_ref, obs, active, d, extra)
        try:
            out = self.backend.solve(x0, u_prev, params)
        except Exception as e:  # noqa: BLE001 - a solver must never take the pod down
            self.backend.reset()
            return self._unsolved("solver_exception", "exception:%s" % (e,))
        if req.time_budget > 0 and out.solve_time > req.time_budget:
            self._count("over_budget")
        reason = self._check(out, u_prev)
        if reason:
            return self._unsolved(reason, out.status, out)
        u = clip_command(out.U[0], u_prev, self.cfg)
        U = np.minimum(np.maximum(out.U, self._u_min), self._u_max)   # off by < BOUND_TOL: onto the bounds
        self._count("optimal" if req.compensated else "uncompensated")
        viol, dmin = obstacle_clearance(out.X, obs, active, self.cfg)
        return MpcResult(solved=True, u=u, solver=self.solver_name, status=out.status, iterations=out.iterations,
                         solve_time=out.solve_time, cpu_time=out.cpu_time, cost=out.cost, obstacle_violation=viol,
                         min_obstacle_distance=dmin, predicted_positions=out.X[:, 0:3].copy(), u_plan=U)

    def _check(self, out, u_prev):
        """Why a solver output must not be used, or ''."""
        if not (np.all(np.isfinite(out.U)) and np.all(np.isfinite(out.X))):
            self.backend.reset()
            return "solver_non_finite"
        if not out.success:
            return "solver_failure"
        u_min, u_max, du_max = self._u_min, self._u_max, self._du_max
        u0 = out.U[0]
        lo = np.maximum(u_min, u_prev - du_max) - BOUND_TOL
        hi = np.minimum(u_max, u_prev + du_max) + BOUND_TOL
        if np.any(out.U < u_min - BOUND_TOL) or np.any(out.U > u_max + BOUND_TOL) \
                or np.any(u0 < lo) or np.any(u0 > hi):
            return "solver_out_of_bounds"
        return ""

    def _unsolved(self, reason, status, out=None):
        """The not-solved answer (counted under ``reason`` and ``unsolved``); ``out``: the
        solver output that was refused, for its timing and iteration count."""
        self._count(reason)
        self._count("unsolved")
        res = MpcResult(False, solver=self.solver_name, status=status, reason=reason)
        if out is not None:
            res.iterations, res.solve_time, res.cpu_time, res.cost = out.iterations, out.solve_time, out.cpu_time, \
                out.cost
        return res
