"""What the MPC pod and the optimizer pod agree on, and nothing else (ROS-free).

The MPC pod (mpc_core) builds an :class:`MpcRequest`; the optimizer pod (solver_guard) answers
with an :class:`MpcResult` that is either solved (a checked first input and the plan it came
from) or not (``reason`` says why). The optimizer keeps no plan: the one fallback, the last
solved :class:`Plan` shifted by the steps since, then hover, is :func:`fallback_command`, used
by mpc_core alone for every step without a solved answer (optimizer failure, timeout, busy,
stale state). :func:`clip_command` is the projection both pods apply so that a command is
always finite, inside the input bounds and inside the rate bounds around the last command.

``cfg`` below is the NMPC configuration (``u_min``, ``u_max``, ``du_max``); the mode values
are paced5g_msgs.modes, the one definition next to ControlStamped.msg.
"""
import math
from dataclasses import dataclass

import numpy as np

from paced5g_msgs.modes import MODE_HOVER, MODE_SHIFTED


@dataclass
class MpcRequest:
    """One solve, in SI units and plain arrays (the wire form is paced5g_msgs/SolveMpc)."""

    x0: np.ndarray                    # (8,) initial state [p, v, phi, theta]
    ref_pos: np.ndarray               # (N+1, 3) aligned reference: point j for stage j
    ref_vel: np.ndarray
    ref_acc: np.ndarray
    u_prev: np.ndarray = None         # (3,) last applied command; None: hover
    obstacles: np.ndarray = None      # (M, 7) rows [p (3), v (3), r_extra] at the time of x0, M <= K,
                                      # most important first; r_extra [m] is added to r_s + r_d; None: none
    compensated: bool = True          # x0 was predicted (False: raw odometry, the paper's "without")
    seq: int = 0
    time_budget: float = 0.0          # [s] (<= 0: none)
    disturbance: np.ndarray = None    # (3,) the observer's acceleration bias d [m/s^2]; None: 0


@dataclass
class MpcResult:
    """The optimizer's answer. ``solved``: ``u`` is the plan's first input, finite and inside
    every bound; otherwise ``u``, ``u_plan`` and ``predicted_positions`` are None and the caller
    falls back. Timing and solver fields are filled whenever the solver ran."""

    solved: bool
    u: np.ndarray = None              # (3,) [F N, phi_d rad, theta_d rad]
    solver: str = ""
    status: str = ""                  # the solver's own status
    reason: str = ""                  # why not solved ("" when solved)
    iterations: int = 0
    solve_time: float = 0.0           # wall time of the solver call [s]
    cpu_time: float = 0.0             # its CPU time [s] (differs from wall time on a loaded machine)
    cost: float = math.nan
    obstacle_violation: float = 0.0   # worst predicted sphere penetration [m]
    min_obstacle_distance: float = math.inf
    predicted_positions: np.ndarray = None   # (N+1, 3)
    u_plan: np.ndarray = None                # (N, 3) the plan u was taken from (for the caller's fallback)


class Plan:
    """The last solved input sequence, the step it was solved for, and the last of its inputs used.

    ``step`` is the MPC's step number the plan was solved for (its input 0 belongs to that step);
    a fallback at step ``n`` takes input ``n - step``, so a plan that became known only some steps
    after its own (a late optimizer answer) is shifted by the steps since, not by the fallbacks
    flown from it. Without a step number each fallback takes the next input. ``late``: the plan
    came from a late answer."""

    def __init__(self):
        self.U = None
        self.X = None
        self.age = 0
        self.step = None
        self.late = False

    def set(self, U, X, step=None, late=False):
        self.U, self.X, self.age = np.array(U, dtype=float), np.array(X, dtype=float), 0
        self.step, self.late = step, bool(late)

    def next_shifted(self, step=None):
        """The input for step ``step`` (None: the next step) of the stored plan and the positions
        from there on, or (None, None) when it is used up. Never an input already used."""
        if self.U is None:
            return None, None
        k = self.age + 1
        if step is not None and self.step is not None:
            k = max(k, int(step) - int(self.step))
        self.age = k
        if k >= len(self.U):
            self.U = self.X = None
            return None, None
        return self.U[k], self.X[k:]


def clip_command(u, u_prev, cfg):
    """Project u into the input bounds and the rate bounds around u_prev (both always finite)."""
    u = np.minimum(np.maximum(np.asarray(u, dtype=float), cfg.u_min), cfg.u_max)
    if u_prev is not None:
        du = cfg.du_max
        u = np.minimum(np.maximum(u, u_prev - du), u_prev + du)
        u = np.minimum(np.maximum(u, cfg.u_min), cfg.u_max)
    return u


def fallback_command(plan, u_prev, hover, cfg, step=None):
    """(u, mode, predicted positions or None): the shifted plan while it lasts (its input for
    step number ``step``, :meth:`Plan.next_shifted`), then hover, approached within the rate
    bounds around ``u_prev``."""
    u, X = plan.next_shifted(step)
    if u is not None and np.all(np.isfinite(u)):
        return clip_command(u, u_prev, cfg), MODE_SHIFTED, X[:, 0:3]
    return clip_command(hover, u_prev, cfg), MODE_HOVER, None
