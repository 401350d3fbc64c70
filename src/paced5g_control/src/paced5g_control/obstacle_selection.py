"""Which obstacles the NMPC gets, and the margin each one's uncertainty adds (ROS-free).

The solver has K = ``nmpc.max_obstacles`` slots. Every active obstacle prediction is flown
forward ballistically (nmpc.obstacle_path, the solver's own model) and compared, stage by stage,
with the drone's predicted path over the horizon: the positions the last command's plan
predicted (one step on: the plan was solved a step ago), or without one a straight line from
x0 at its velocity. Its closest approach (distance d_c at time t_c) ranks it; the K nearest
go to the solver, nearest first, the rest are counted (``obstacles_over_capacity``). The
distance is along time, not between the two curves as sets: a ball that crosses the drone's
path after the drone has passed is far, one that meets it is near.

The margin: the prediction's standard deviations (PredictedObstacle.position_sigma [m] at the
time of x0, velocity_sigma [m/s]) grow along the horizon as sigma_p + sigma_v t (the
constant-velocity part of the covariance propagation); what matters is that growth at the
moment the ball is closest, so r_extra = k_sigma (sigma_p + sigma_v t_c), capped at
``obstacle_margin_max``. One number per obstacle keeps the solver's sphere a sphere, and it is
the largest inflation the closest stage needs (earlier stages are farther from the ball).
"""
import collections

import numpy as np

from paced5g_control.nmpc import obstacle_path

ObstacleInput = collections.namedtuple("ObstacleInput", "id x position_sigma velocity_sigma active")
ObstacleInput.__doc__ = ("One obstacle prediction as numbers: id, x ndarray(6) [p, v] at the time of the UAV's "
                         "state, position_sigma [m], velocity_sigma [m/s], active (only active ones are avoided).")

ObstacleSet = collections.namedtuple("ObstacleSet", "made_at obstacles")
ObstacleSet.__doc__ = "A PredictedObstacles as numbers: made_at [s edge], a tuple of ObstacleInput."


def drone_path(x0, predicted, cfg):
    """(N+1, 3) drone positions at j Ts from x0's time: the last plan's, one step on and held at
    its end, or a straight line at x0's velocity without one."""
    n = cfg.horizon + 1
    if predicted is not None and len(predicted) >= 2:
        P = np.asarray(predicted, dtype=float)[1:n + 1]
        if len(P) < n:
            P = np.vstack([P, np.tile(P[-1], (n - len(P), 1))])
        return P
    x0 = np.asarray(x0, dtype=float)
    return x0[None, 0:3] + (np.arange(n) * cfg.Ts)[:, None] * x0[None, 3:6]


def closest_approach(ob, path, cfg):
    """(distance [m], time [s]) of the obstacle's ballistic path's closest approach to ``path``."""
    d = np.linalg.norm(obstacle_path(ob.x[0:3], ob.x[3:6], cfg) - path, axis=1)
    j = int(np.argmin(d))
    return float(d[j]), j * cfg.Ts


def select(obstacles, x0, predicted, nmpc, mpc):
    """(rows (M, 7) [p, v, r_extra], nearest first, M <= K; how many active ones were left out)."""
    live = [ob for ob in obstacles if ob.active]
    if not live:
        return np.zeros((0, 7)), 0
    path = drone_path(x0, predicted, nmpc)
    ranked = sorted((closest_approach(ob, path, nmpc) + (i,) for i, ob in enumerate(live)))
    K = nmpc.max_obstacles
    rows = np.empty((min(K, len(ranked)), 7))
    for r, (_d, t_c, i) in zip(rows, ranked):
        ob = live[i]
        r[0:6] = ob.x[0:6]
        r[6] = min(mpc.obstacle_margin_max, mpc.obstacle_k_sigma * (ob.position_sigma + ob.velocity_sigma * t_c))
    return rows, max(0, len(ranked) - K)
