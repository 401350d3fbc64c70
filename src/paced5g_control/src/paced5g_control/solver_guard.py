"""The optimizer pod's logic: validate a request, solve, check the result, fall back (ROS-free).

Whatever happens, the command returned is finite, inside the input bounds and inside the
roll/pitch rate bounds around the last applied command. The chain is

  1. the solver's first input (mode OPTIMAL, or UNCOMPENSATED when the initial state was not
     predicted), if the solver succeeded and its result is finite and inside the bounds;
  2. else the last good plan shifted by the number of steps since it was computed (SHIFTED),
     while that plan lasts;
  3. else hover: F = m g, level attitude, approached within the rate bounds (HOVER).

The diagnostics say which, why, and count every cause.
"""
import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from paced5g_control.model import NU, NX
from paced5g_control.nmpc import clip_command, obstacle_clearance, obstacle_path, reference_states
from paced5g_control.solvers import DEFAULT_SOLVER, make_solver

# Same values as paced5g_msgs/ControlStamped MODE_* (checked by a unit test).
MODE_OPTIMAL, MODE_SHIFTED, MODE_HOVER, MODE_UNCOMPENSATED = 0, 1, 2, 3
MODE_NAMES = {MODE_OPTIMAL: "optimal", MODE_SHIFTED: "shifted", MODE_HOVER: "hover",
              MODE_UNCOMPENSATED: "uncompensated"}
BOUND_TOL = 1e-5   # solver results this close to a bound are clipped onto it, farther is a failure


@dataclass
class MpcRequest:
    """One solve, in SI units and plain arrays (the optimizer node fills it from SolveMpc)."""

    x0: np.ndarray                    # (8,) initial state [p, v, phi, theta]
    ref_pos: np.ndarray               # (N+1, 3) aligned reference: point j for stage j
    ref_vel: np.ndarray
    ref_acc: np.ndarray
    u_prev: np.ndarray = None         # (3,) last applied command; None: hover
    obstacle_active: bool = False
    obstacle_pos: np.ndarray = None   # (3,) predicted obstacle position at the time of x0
    obstacle_vel: np.ndarray = None
    compensated: bool = True          # x0 was predicted (False: raw odometry, the paper's "without")
    seq: int = 0
    time_budget: float = 0.0          # [s] (<= 0: none)


@dataclass
class MpcResult:
    u: np.ndarray                     # (3,) command to apply: finite, inside every bound
    mode: int
    solver: str
    status: str
    success: bool
    iterations: int = 0
    solve_time: float = 0.0           # wall time of the solver call [s]
    cpu_time: float = 0.0             # its CPU time [s] (differs from wall time on a loaded machine)
    cost: float = math.nan
    obstacle_violation: float = 0.0   # worst predicted sphere penetration [m]
    min_obstacle_distance: float = math.inf
    predicted_positions: np.ndarray = None   # (N+1, 3)
    u_plan: np.ndarray = None                # (N, 3) the plan u was taken from (for the caller's fallback)
    reason: str = ""                         # why a fallback was used ("" for an optimal command)
    counters: "OrderedDict" = field(default_factory=OrderedDict)


OPTIMIZER_KEYS = ("solver", "cache_dir", "compiler", "compiler_flags", "solvers")


def optimizer_from_params(opt_params, nmpc_params, model_params, cache_dir=None):
    """The NmpcOptimizer that the ``optimizer``, ``nmpc`` and ``uav_model`` parameters describe
    (the optimizer node and ``solver_cache --build`` both build it here, so their keys agree)."""
    from paced5g_control.model import ModelParams
    from paced5g_control.nmpc import NmpcConfig
    from paced5g_control.solver_cache import SolverCache

    p = dict(opt_params or {})
    unknown = sorted(set(p) - set(OPTIMIZER_KEYS))
    if unknown:
        raise ValueError("optimizer: unknown parameter(s) %s" % ", ".join(unknown))
    solver = str(p.get("solver", DEFAULT_SOLVER))
    options = dict((p.get("solvers") or {}).get(solver) or {})
    cache = SolverCache(cache_dir or p.get("cache_dir") or None, compiler=str(p.get("compiler", "gcc")),
                        flags=tuple(p.get("compiler_flags", ("-O1",))))
    return NmpcOptimizer(NmpcConfig.from_dict(nmpc_params or {}), ModelParams.from_dict(model_params or {}),
                         solver, options, cache)


class Plan:
    """The last good input sequence and how many steps of it have been used since."""

    def __init__(self):
        self.U = None
        self.X = None
        self.age = 0

    def set(self, U, X):
        self.U, self.X, self.age = np.array(U, dtype=float), np.array(X, dtype=float), 0

    def next_shifted(self):
        """The input for the next step of the stored plan, or None when it is used up."""
        if self.U is None:
            return None, None
        self.age += 1
        if self.age >= len(self.U):
            self.U = self.X = None
            return None, None
        return self.U[self.age], self.X[self.age:]


def fallback_command(plan, u_prev, hover, cfg):
    """(u, mode, predicted positions): shifted plan while it lasts, then hover; clipped."""
    u, X = plan.next_shifted()
    if u is not None and np.all(np.isfinite(u)):
        return clip_command(u, u_prev, cfg), MODE_SHIFTED, X[:, 0:3]
    return clip_command(hover, u_prev, cfg), MODE_HOVER, None


class NmpcOptimizer:
    """A solver back-end behind request validation, result checks and the fallback chain."""

    COUNTERS = ("requests", "optimal", "uncompensated", "fallback_shifted", "fallback_hover",
                "solver_failure", "solver_non_finite", "solver_out_of_bounds", "solver_exception",
                "invalid_state", "invalid_reference", "invalid_obstacle", "obstacle_inactive",
                "over_budget")

    def __init__(self, cfg, model, solver=DEFAULT_SOLVER, options=None, cache=None):
        self.cfg, self.model = cfg, model
        self.solver_name = solver
        self.backend = make_solver(solver, cfg, model, options, cache)
        self.problem = self.backend.problem
        self.plan = Plan()
        self.counters = OrderedDict((k, 0) for k in self.COUNTERS)

    def reset(self):
        """Forget the warm start, the plan and the counters (a new flight)."""
        self.backend.reset()
        self.plan = Plan()
        self.counters = OrderedDict((k, 0) for k in self.COUNTERS)

    def _count(self, key):
        self.counters[key] = self.counters.get(key, 0) + 1

    def _u_prev(self, u_prev):
        if u_prev is None or len(u_prev) != NU or not np.all(np.isfinite(u_prev)):
            return self.model.hover_input()
        return clip_command(np.asarray(u_prev, dtype=float), None, self.cfg)

    def _validate(self, req):
        """The reason a request cannot be solved, or ''."""
        n = self.cfg.horizon + 1
        x0 = np.asarray(req.x0, dtype=float).reshape(-1)
        if x0.shape != (NX,) or not np.all(np.isfinite(x0)):
            self._count("invalid_state")
            return "invalid_state"
        for a in (req.ref_pos, req.ref_vel, req.ref_acc):
            a = np.asarray(a, dtype=float)
            if a.shape != (n, 3) or not np.all(np.isfinite(a)):
                self._count("invalid_reference")
                return "invalid_reference"
        return ""

    def _obstacle(self, req):
        if not req.obstacle_active:
            self._count("obstacle_inactive")
            return np.full((self.cfg.horizon + 1, 3), 1e3), False
        p, v = req.obstacle_pos, req.obstacle_vel
        ok = p is not None and v is not None and np.all(np.isfinite(p)) and np.all(np.isfinite(v))
        if not ok:
            self._count("invalid_obstacle")
            return np.full((self.cfg.horizon + 1, 3), 1e3), False
        return obstacle_path(p, v, self.cfg), True

    def solve(self, req):
        """Always returns an MpcResult whose ``u`` is safe to send."""
        self._count("requests")
        u_prev = self._u_prev(req.u_prev)
        reason = self._validate(req)
        if reason:
            return self._fallback(u_prev, reason, "invalid_request", 0.0)
        obs, active = self._obstacle(req)
        x_ref, u_ref = reference_states(req.ref_pos, req.ref_vel, req.ref_acc, self.model, self.cfg)
        x0 = np.asarray(req.x0, dtype=float).reshape(NX)
        params = self.problem.pack_params(x0, u_prev, x_ref, u_ref, obs, active)
        try:
            out = self.backend.solve(x0, u_prev, params)
        except Exception as e:  # noqa: BLE001 - a solver must never take the pod down
            self._count("solver_exception")
            self.backend.reset()
            return self._fallback(u_prev, "solver_exception", "exception:%s" % (e,), 0.0)
        if req.time_budget > 0 and out.solve_time > req.time_budget:
            self._count("over_budget")
        reason = self._check(out, u_prev)
        if reason:
            res = self._fallback(u_prev, reason, out.status, out.solve_time)
            res.iterations, res.cost = out.iterations, out.cost
            return res
        u = clip_command(out.U[0], u_prev, self.cfg)
        U = np.minimum(np.maximum(out.U, self.cfg.u_min), self.cfg.u_max)   # off by < BOUND_TOL: onto the bounds
        self.plan.set(U, out.X)
        mode = MODE_OPTIMAL if req.compensated else MODE_UNCOMPENSATED
        self._count(MODE_NAMES[mode])
        viol, dmin = obstacle_clearance(out.X, obs, active, self.cfg)
        return MpcResult(u, mode, self.solver_name, out.status, out.success, out.iterations, out.solve_time,
                         out.cpu_time, out.cost, viol, dmin, out.X[:, 0:3].copy(), U, "", self.counters)

    def _check(self, out, u_prev):
        """Why a solver output must not be used, or ''."""
        if not (np.all(np.isfinite(out.U)) and np.all(np.isfinite(out.X))):
            self._count("solver_non_finite")
            self.backend.reset()
            return "solver_non_finite"
        if not out.success:
            self._count("solver_failure")
            return "solver_failure"
        cfg = self.cfg
        u0 = out.U[0]
        lo = np.maximum(cfg.u_min, u_prev - cfg.du_max) - BOUND_TOL
        hi = np.minimum(cfg.u_max, u_prev + cfg.du_max) + BOUND_TOL
        if np.any(out.U < cfg.u_min - BOUND_TOL) or np.any(out.U > cfg.u_max + BOUND_TOL) \
                or np.any(u0 < lo) or np.any(u0 > hi):
            self._count("solver_out_of_bounds")
            return "solver_out_of_bounds"
        return ""

    def _fallback(self, u_prev, reason, status, solve_time):
        u, mode, X = fallback_command(self.plan, u_prev, self.model.hover_input(), self.cfg)
        self._count("fallback_shifted" if mode == MODE_SHIFTED else "fallback_hover")
        plan = None if self.plan.U is None else self.plan.U[self.plan.age:]
        return MpcResult(u, mode, self.solver_name, status, False, 0, solve_time, 0.0, math.nan, 0.0, math.inf,
                         X, plan, reason, self.counters)

