"""A ROS-free closed loop for benchmarks and tests: plant, link delays, estimator, MPC, optimizer.

Everything the edge pods run is used unchanged (estimation_core.StateEstimatorCore,
mpc_core.MpcCore, solver_guard.NmpcOptimizer, trajectory shapes); only ROS is replaced by an
event queue on one simulated clock:

- the plant ("model": eqs. 1-4 integrated with RK4; "sim": this package's rigid body, rotors,
  firmware attitude loop and mocap) advances in steps of ``dt``;
- odometry is sampled at ``odom_rate`` and reaches the edge ``delay_up`` later, where the
  estimator predicts and the MPC stores the prediction (as the state_estimator node does on
  every odometry);
- every Ts the MPC takes its stamp, solves, and the command reaches the drone ``delay_down``
  later (plus the measured solve time when ``solve_time_as_delay``); its loop-back reaches the
  edge another ``delay_up`` later and feeds the delay estimator;
- an optional ball is thrown to pass through the reference at a given time.

``run(cfg)`` returns a LoopResult with the time series and the metrics the benchmarks print.
"""
import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.model import ModelParams, rk4_step
from paced5g_control.mpc_core import MpcConfig, MpcCore, ReferenceInput, state_input
from paced5g_control.nmpc import NmpcConfig
from paced5g_control.odometry import OdometrySample
from paced5g_control.solver_guard import MODE_OPTIMAL, MODE_UNCOMPENSATED, NmpcOptimizer
from paced5g_control.trajectory import make_shape, sample_horizon
from paced5g_msgs.crazyflie_cmd import command_to_twist_fields
from paced5g_msgs.rotations import quaternion_to_euler_zyx
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config

UNSTABLE_ERROR = 1.0  # [m] a tracking error beyond this ends the run as diverged


@dataclass
class LoopConfig:
    duration: float = 20.0            # [s]
    settle: float = 4.0               # not counted in the RMS [s]
    delay_up: float = 0.0             # odometry and loop-back, drone -> edge [s]
    delay_down: float = 0.0           # command, edge -> drone [s]
    solve_time_as_delay: bool = False  # the command leaves only when the solve is done
    predictor: str = "rollout"        # state_estimator predictor; "none" = compensation off
    plant: str = "model"              # "model" or "sim"
    dt: float = 0.001                 # plant step [s]
    odom_rate: float = 100.0          # [Hz] (model plant; the sim has its own mocap rate)
    trajectory: dict = field(default_factory=lambda: {"shape": "fast_circle"})
    reference_extra: int = 15         # reference points beyond N+1 (as the generator publishes)
    obstacle: dict = None             # {"t_cross": s, "offset": [m, m, m], "lead_time": s}
    solver: str = "rti_hpipm"
    solver_options: dict = field(default_factory=dict)
    nmpc: dict = field(default_factory=dict)
    estimator: dict = field(default_factory=dict)
    mpc: dict = field(default_factory=dict)


@dataclass
class LoopResult:
    t: np.ndarray                    # tick times [s]
    position: np.ndarray             # true position at the ticks (K, 3)
    reference: np.ndarray            # reference position at the ticks (K, 3)
    commands: np.ndarray             # (K, 3) sent
    modes: np.ndarray
    solve_times: np.ndarray          # [s], optimizer calls only
    predicted_violation: np.ndarray  # solver-reported sphere penetration per tick [m]
    estimation_error: np.ndarray     # |predicted - true position| at the predicted instant [m]
    metrics: dict
    counters: dict


class ModelPlant:
    """Eqs. 1-4 integrated exactly (RK4, u held between commands); odometry without noise."""

    def __init__(self, model, x0, dt):
        self.model, self.x, self.dt = model, np.array(x0, dtype=float), dt
        self.u = model.hover_input()
        self.mocap_period = None

    def apply(self, u, t):
        self.u = np.array(u, dtype=float)

    def step(self):
        self.x = rk4_step(self.x, self.u, self.model, self.dt)

    def truth(self):
        return self.x.copy()

    def odometry(self, t):
        x = self.x
        return OdometrySample(t, x[0:3].copy(), x[3:6].copy(), x[6], x[7], 0.0, True)


class SimPlant:
    """paced5g_sim's CrazyflieSim: cmd_vel through the driver and firmware, noisy mocap."""

    def __init__(self, position):
        cfg, _ = load_config()
        self.sim = CrazyflieSim(cfg, Scenario(start=tuple(position), held_until_thrust=True, time_origin="start"))
        self.dt = cfg.dt
        self.sim.command(0.0, 0.0, 0.0, 0.0)   # what the onboard tunnel does: release the thrust lock

    def apply(self, u, t):
        f = command_to_twist_fields(u[0], u[1], u[2], 0.0)
        self.sim.command(f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"])

    def step(self):
        self.sim.step()

    def truth(self):
        g = self.sim.ground_truth()
        return np.array(list(g["position"]) + list(g["velocity"]) + [g["roll"], g["pitch"]])

    def odometry(self, t):
        """The mocap sample due now, or None."""
        if not self.sim.mocap_due():
            return None
        _active, pos, q, vel = self.sim.sample_mocap()["uav"]
        roll, pitch, yaw = quaternion_to_euler_zyx(q[1], q[2], q[3], q[0])
        return OdometrySample(t, np.array(pos), np.array(vel), roll, pitch, yaw, True)


class Ball:
    """A ball under gravity passing through ``target`` at ``t_cross``, launched ``lead_time`` before."""

    def __init__(self, target, t_cross, offset, lead_time, gravity=9.81, floor=0.0):
        self.g = np.array([0.0, 0.0, -gravity])
        self.t0 = t_cross - lead_time
        self.p0 = np.asarray(target, float) + np.asarray(offset, float)
        self.v0 = (np.asarray(target, float) - self.p0) / lead_time - 0.5 * self.g * lead_time
        self.floor = floor

    def state(self, t):
        """(active, position, velocity) at time t."""
        if t < self.t0:
            return False, self.p0.copy(), np.zeros(3)
        d = t - self.t0
        p = self.p0 + self.v0 * d + 0.5 * self.g * d * d
        return bool(p[2] >= self.floor), p, self.v0 + self.g * d


def _make_plant(cfg, model, p_start):
    if cfg.plant == "sim":
        return SimPlant(p_start)
    if cfg.plant != "model":
        raise ValueError("plant must be model or sim, got %r" % (cfg.plant,))
    return ModelPlant(model, np.r_[p_start, np.zeros(5)], cfg.dt)


def run(cfg, model=None, optimizer=None):
    """Fly ``cfg.duration`` seconds; returns a LoopResult. ``optimizer`` may be shared between runs."""
    model = model or ModelParams()
    ncfg = NmpcConfig.from_dict(cfg.nmpc)
    Ts, N = ncfg.Ts, ncfg.horizon
    if optimizer is None:
        optimizer = NmpcOptimizer(ncfg, model, cfg.solver, cfg.solver_options)
    else:
        optimizer.reset()
    est_cfg = dict(cfg.estimator)
    if cfg.predictor == "none":
        est_cfg.setdefault("compensation", False)
    else:
        est_cfg.setdefault("predictor", cfg.predictor)
    est = StateEstimatorCore(model, est_cfg)
    core = MpcCore(MpcConfig.from_dict(dict({"rate": 1.0 / Ts}, **cfg.mpc)), ncfg, model)
    shape = make_shape(dict(cfg.trajectory))
    p_start = shape(0.0)[0]
    plant = _make_plant(cfg, model, p_start)
    dt = plant.dt
    ball = None
    if cfg.obstacle:
        ob = cfg.obstacle
        ball = Ball(shape(ob["t_cross"])[0], ob["t_cross"], ob.get("offset", (1.5, 0.0, -0.2)),
                    ob.get("lead_time", 0.8), model.gravity)
    events, order = [], [0]

    def push(t, kind, payload):
        order[0] += 1
        heapq.heappush(events, (t, order[0], kind, payload))

    n_steps = int(round(cfg.duration / dt))
    odom_every = max(1, int(round(1.0 / (cfg.odom_rate * dt))))
    next_tick = 0.0
    truth_t, truth_p = [], []
    log = {k: [] for k in ("t", "p", "ref", "u", "mode", "viol", "solve", "cpu")}
    preds = []                      # (target time, predicted position)
    worst_pen, min_dist, diverged = 0.0, math.inf, False
    safe = ncfg.r_s + ncfg.r_d
    for step in range(n_steps + 1):
        t = step * dt
        # 1. deliveries due by now, in time order
        while events and events[0][0] <= t + 1e-12:
            te, _, kind, pl = heapq.heappop(events)
            if kind == "cmd":               # a command lands on the drone
                seq, stamp, u = pl
                plant.apply(u, te)
                push(te + cfg.delay_up, "loopback", pl)
            elif kind == "loopback":
                seq, stamp, u = pl
                est.on_loopback(seq, stamp, u, Ts, te)
            elif kind == "odom":
                uav, obs = pl
                est.on_uav_odometry(uav, te)
                if obs is not None:
                    est.on_obstacle_odometry(obs, te)
                pu, po = est.predict_uav(te), est.predict_obstacle(te)
                core.on_state(state_input(pu, te))
                core.on_obstacle(state_input(po, te))
                if pu.active and pu.tau > 0:
                    preds.append((pu.measurement_stamp + pu.tau, pu.x[0:3].copy()))
        # 2. the MPC's tick
        if t + 1e-12 >= next_tick:
            now = next_tick
            next_tick += Ts
            P, V, A = sample_horizon(shape, now, Ts, N + cfg.reference_extra)
            core.on_reference(ReferenceInput(now, Ts, P, V, A))
            req, info = core.prepare(now)
            solve = 0.0
            res = None
            if req is not None:
                res = optimizer.solve(req)
                solve = res.solve_time
                log["solve"].append(solve)
                log["cpu"].append(res.cpu_time)
            u = None
            if req is not None or info["send"]:
                u, mode, seq = core.finish(res)
            if u is not None:
                est.on_command(seq, now, u, Ts)
                push(now + cfg.delay_down + (solve if cfg.solve_time_as_delay else 0.0), "cmd", (seq, now, u))
                x = plant.truth()
                log["t"].append(now)
                log["p"].append(x[0:3])
                log["ref"].append(shape(now)[0])
                log["u"].append(u)
                log["mode"].append(mode)
                log["viol"].append(res.obstacle_violation if res is not None else 0.0)
                err = np.linalg.norm(x[0:3] - log["ref"][-1])
                if not (np.all(np.isfinite(x)) and err < UNSTABLE_ERROR) and now > cfg.settle:
                    diverged = True
                    break
        # 3. odometry sampled now
        sample = plant.odometry(t) if cfg.plant == "sim" else (plant.odometry(t) if step % odom_every == 0 else None)
        if sample is not None:
            obs = None
            if ball is not None:
                active, bp, bv = ball.state(t)
                obs = OdometrySample(t, bp, bv, 0.0, 0.0, 0.0, active)
            push(t + cfg.delay_up, "odom", (sample, obs))
        # 4. physics
        x = plant.truth()
        truth_t.append(t)
        truth_p.append(x[0:3])
        if ball is not None:
            active, bp, _ = ball.state(t)
            if active:
                d = float(np.linalg.norm(bp - x[0:3]))
                min_dist = min(min_dist, d)
                worst_pen = max(worst_pen, safe - d)
        plant.step()
    return _result(cfg, ncfg, log, truth_t, truth_p, preds, worst_pen, min_dist, diverged, core, optimizer)


def _result(cfg, ncfg, log, truth_t, truth_p, preds, worst_pen, min_dist, diverged, core, optimizer):
    t = np.array(log["t"])
    pos, ref = np.array(log["p"]).reshape(-1, 3), np.array(log["ref"]).reshape(-1, 3)
    U = np.array(log["u"]).reshape(-1, 3)
    modes = np.array(log["mode"], dtype=int)
    solve = np.array(log["solve"])
    err = np.linalg.norm(pos - ref, axis=1)
    m = t >= cfg.settle
    tt, tp = np.array(truth_t), np.array(truth_p).reshape(-1, 3)
    est_err = []
    for t_target, p_hat in preds:
        if tt.size and t_target <= tt[-1]:
            i = int(np.searchsorted(tt, t_target))
            est_err.append(float(np.linalg.norm(tp[min(i, len(tp) - 1)] - p_hat)))
    est_err = np.array(est_err)
    du = np.abs(np.diff(U[:, 1:3], axis=0)) if len(U) > 1 else np.zeros((0, 2))
    bound_excess = max(0.0, float(np.max(np.r_[ncfg.u_min - U.min(axis=0), U.max(axis=0) - ncfg.u_max]))) \
        if len(U) else 0.0
    rate_excess = max(0.0, float(np.max(du - [ncfg.dphi_max, ncfg.dtheta_max]))) if len(du) else 0.0

    def pct(q):
        return float(np.percentile(solve, q)) if solve.size else math.nan

    metrics = {
        "rms": float(np.sqrt(np.mean(err[m] ** 2))) if np.any(m) else math.nan,
        "rms_xyz": np.sqrt(np.mean((pos[m] - ref[m]) ** 2, axis=0)).tolist() if np.any(m) else [math.nan] * 3,
        "max_error": float(err[m].max()) if np.any(m) else math.nan,
        "diverged": bool(diverged),
        "solve_p50": pct(50), "solve_p95": pct(95), "solve_p99": pct(99),
        "solve_max": float(solve.max()) if solve.size else math.nan,
        "solves": int(solve.size),
        "cpu_p50": float(np.median(log["cpu"])) if log["cpu"] else math.nan,
        "failures": int(np.sum((modes != MODE_OPTIMAL) & (modes != MODE_UNCOMPENSATED))),
        "true_penetration": float(max(0.0, worst_pen)),
        "min_obstacle_distance": float(min_dist),
        "predicted_violation": float(np.max(log["viol"])) if log["viol"] else 0.0,
        "bound_excess": bound_excess, "rate_excess": rate_excess,
        "estimation_rms": float(np.sqrt(np.mean(est_err ** 2))) if est_err.size else math.nan,
    }
    counters = dict(core.counters)
    counters.update(("opt_" + k, v) for k, v in optimizer.counters.items())
    return LoopResult(t, pos, ref, U, modes, solve, np.array(log["viol"]), est_err, metrics, counters)
