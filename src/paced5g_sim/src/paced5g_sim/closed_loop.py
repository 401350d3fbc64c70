"""A ROS-free closed loop for benchmarks and tests: plant, link delays, estimator, MPC, optimizer.

Everything the edge pods run is used unchanged, through the library facade
paced5g_control.edge_controller.EdgeController (the estimator with its delay estimate,
disturbance observer and predictor, the MPC core, the optimizer, the MPC's wait for a fresh
prediction) and the trajectory shapes; only ROS is replaced by an event queue on one simulated
clock:

- the plant ("model": eqs. 1-4 integrated with RK4; "sim": this package's rigid body, rotors,
  firmware attitude loop and mocap, with the truth's departure from the model set by
  ``mismatch`` (a config/crazyflie.yaml preset; None: the file's default) and
  ``mismatch_overrides``) advances in steps of ``dt``;
- odometry is sampled at ``odom_rate`` and reaches the edge ``delay_up`` later, where the
  estimator predicts and the MPC stores the prediction (as the state_estimator node does on
  every odometry);
- every Ts (after waiting up to mpc.wait_for_state for a fresh prediction, as the pod does)
  the MPC takes its stamp, solves, and the command reaches the drone ``delay_down``
  later (plus the measured solve time when ``solve_time_as_delay``); its loop-back reaches the
  edge another ``delay_up`` later and feeds the delay estimator;
- balls (paced5g_sim.obstacle, the simulator's): ``throws`` (Throw's or scenario-file mappings,
  several balls at once by their ``ball`` index) and/or the one ``obstacle`` crossing the reference
  at a given time. With the sim plant they fly in the simulator and its mocap measures them (noisy
  positions, the bridge's velocity estimate), as the scenario files do; with the model plant they are
  measured exactly. Each reaches the edge with the UAV's odometry as stream ``obstacle_<i>``; the
  estimator's obstacle predictions after each odometry are kept (``LoopResult.obstacle_predictions``)
  with each ball's true closest approach per throw (``LoopResult.closest``).

``run(cfg)`` returns a LoopResult with the time series and the metrics the benchmarks print.
"""
import dataclasses
import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from paced5g_control.edge_controller import EdgeController
from paced5g_control.model import rk4_step
from paced5g_control.mpc_core import ReferenceInput
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import EstimatorConfig, ModelParams, MpcConfig, NmpcConfig, TrajectoryConfig
from paced5g_control.solver_guard import NmpcOptimizer
from paced5g_control.trajectory import make_shape, sample_horizon
from paced5g_msgs.crazyflie_cmd import command_to_twist_fields
from paced5g_msgs.modes import SOLVED_MODES
from paced5g_msgs.params import Params
from paced5g_msgs.rotations import quaternion_to_euler_zyx
from paced5g_sim.obstacle import Ball, Throw, make_balls
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config

UNSTABLE_ERROR = 1.0  # [m] a tracking error beyond this ends the run as diverged
# LoopResult.obstacle_predictions columns: edge time of the prediction, ball id, the instant it is
# for (measurement_stamp + tau), the predicted position (3), active, samples, position_sigma, ended
OBSTACLE_COLUMNS = ("made_at", "id", "t_target", "x", "y", "z", "active", "samples", "position_sigma", "ended")


@dataclass
class Crossing(Params):
    """A ball thrown to pass through the reference at ``t_cross`` (the closed loop's obstacle)."""

    SECTION = "obstacle"

    t_cross: float = 4.0                   # when it crosses the reference point [s]
    offset: tuple = (1.5, 0.0, -0.2)       # launch point minus that point [m]
    lead_time: float = 0.8                 # launched this long before the crossing [s]

    def check(self):
        if not self.lead_time > 0:
            raise ValueError("obstacle.lead_time must be positive")


@dataclass
class LoopConfig:
    duration: float = 20.0            # [s]
    settle: float = 4.0               # not counted in the RMS [s]
    delay_up: float = 0.0             # odometry and loop-back, drone -> edge [s]
    delay_down: float = 0.0           # command, edge -> drone [s]
    solve_time_as_delay: bool = False  # the command leaves only when the solve is done
    predictor: str = "rollout"        # state_estimator predictor; "none" = compensation off
    plant: str = "model"              # "model" or "sim"
    mismatch: str = None              # sim plant: nominal | realistic | stress (None: crazyflie.yaml's)
    mismatch_overrides: dict = None   # sim plant: Mismatch fields over the preset (mass_scale, wind, ...)
    dt: float = 0.001                 # plant step [s]
    yaw: float = 0.0                  # sim plant: the drone's heading at the start [rad] (the mpc holds mpc.yaw_setpoint)
    odom_rate: float = 100.0          # [Hz] (model plant; the sim has its own mocap rate)
    trajectory: dict = field(default_factory=lambda: {"shape": "fast_circle"})  # TrajectoryConfig mapping
    obstacle: dict = None             # a Crossing mapping ({"t_cross": s, "offset": [m]*3, "lead_time": s})
    throws: list = None               # obstacle.Throw's or their scenario-file mappings (ball 0, 1, ...)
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
    disturbance: np.ndarray = None   # (K, 4) [edge time s, d_x, d_y, d_z m/s^2] at each accepted odometry
    obstacle_predictions: np.ndarray = None  # (P, 10) per ball per odometry: OBSTACLE_COLUMNS
    closest: dict = None             # (ball, launch number) -> (distance [m], time [s]) true centre to centre
    yaw: np.ndarray = None           # true yaw at the ticks [rad] (K,) (the model plant has none: 0)


class ModelPlant:
    """Eqs. 1-4 integrated exactly (RK4, u held between commands); odometry without noise."""

    def __init__(self, model, x0, dt):
        self.model, self.x, self.dt = model, np.array(x0, dtype=float), dt
        self.u = model.hover_input()
        self.mocap_period = None

    def apply(self, u, t, yaw_rate=0.0):
        """The model has no yaw: ``yaw_rate`` is ignored."""
        self.u = np.array(u, dtype=float)

    def step(self):
        self.x = rk4_step(self.x, self.u, self.model, self.dt)

    def truth(self):
        return self.x.copy()

    def true_yaw(self):
        return 0.0

    def odometry(self, t):
        x = self.x
        return OdometrySample(t, x[0:3].copy(), x[3:6].copy(), x[6], x[7], 0.0, True)


class SimPlant:
    """paced5g_sim's CrazyflieSim: cmd_vel through the driver and firmware, noisy mocap."""

    def __init__(self, position, mismatch=None, overrides=None, yaw=0.0, throws=()):
        cfg, _ = load_config(mismatch=mismatch, overrides=overrides)
        self.cfg = cfg
        self.sim = CrazyflieSim(cfg, Scenario(start=tuple(position), yaw=float(yaw), held_until_thrust=True,
                                              time_origin="start", throws=list(throws)))
        self.balls = self.sim.balls
        self.ball_samples = None               # {ball: OdometrySample} of the latest mocap sample
        self.dt = cfg.dt
        self.yaw = float(yaw)                  # the latest mocap yaw, as the onboard arbiter keeps it
        self.sim.command(0.0, 0.0, 0.0, 0.0)   # what the onboard tunnel does: release the thrust lock

    def apply(self, u, t, yaw_rate=0.0):
        """The onboard arbiter's conversion: tilts rotated into the latest mocap heading."""
        f = command_to_twist_fields(u[0], u[1], u[2], yaw_rate, self.yaw)
        self.sim.command(f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"])

    def step(self):
        self.sim.step()

    def truth(self):
        g = self.sim.ground_truth()
        return np.array(list(g["position"]) + list(g["velocity"]) + [g["roll"], g["pitch"]])

    def true_yaw(self):
        return self.sim.quad.euler()[2]

    def odometry(self, t):
        """The mocap sample due now, or None."""
        if not self.sim.mocap_due():
            return None
        s = self.sim.sample_mocap()
        _active, pos, q, vel = s["uav"]
        self.ball_samples = {i: OdometrySample(t, np.array(s[n][1]), np.array(s[n][3]), 0.0, 0.0, 0.0, s[n][0])
                             for i, n in enumerate(self.sim.ball_names)}
        roll, pitch, yaw = quaternion_to_euler_zyx(q[1], q[2], q[3], q[0])
        self.yaw = yaw
        return OdometrySample(t, np.array(pos), np.array(vel), roll, pitch, yaw, True)


def crossing_ball(target, t_cross, offset=(1.5, 0.0, -0.2), lead_time=0.8, gravity=9.81):
    """The simulator's Ball with one throw from ``target + offset`` that passes through
    ``target`` at ``t_cross``, launched ``lead_time`` before (the benchmarks' crossing)."""
    target = tuple(float(c) for c in target)
    start = tuple(t + float(o) for t, o in zip(target, offset))
    throw = Throw(t=t_cross - lead_time, start=start, aim_point=target, lead_time=lead_time)
    return Ball([throw], floor_z=0.0, gravity=gravity)


def _throws(cfg, shape, gravity):
    """Every Throw of ``cfg``: its ``throws`` and the ``obstacle`` crossing (then the last ball)."""
    out = [th if isinstance(th, Throw) else Throw.from_dict(th) for th in (cfg.throws or [])]
    if cfg.obstacle:
        ob = Crossing.from_dict(cfg.obstacle)
        th = crossing_ball(shape(ob.t_cross)[0], ob.t_cross, ob.offset, ob.lead_time, gravity).throws[0]
        out.append(dataclasses.replace(th, ball=max([t.ball + 1 for t in out] + [0])))
    return out


def _make_plant(cfg, model, p_start, throws=()):
    if cfg.plant == "sim":
        return SimPlant(p_start, cfg.mismatch, cfg.mismatch_overrides, cfg.yaw, throws)
    if cfg.plant != "model":
        raise ValueError("plant must be model or sim, got %r" % (cfg.plant,))
    return ModelPlant(model, np.r_[p_start, np.zeros(5)], cfg.dt)


def _estimator(cfg):
    """The estimator's config: ``cfg.estimator`` typed, ``cfg.predictor`` where it says nothing."""
    given = set(cfg.estimator or {})
    est = EstimatorConfig.from_dict(cfg.estimator)
    if cfg.predictor == "none":
        if "compensation" not in given:
            est = dataclasses.replace(est, compensation=False)
    elif "predictor" not in given:
        est = dataclasses.replace(est, predictor=cfg.predictor)
    est.check()
    return est


class _Flight:
    """One run's state: the plant, the edge pipeline, the event queue and the logs.

    A plant step of ``dt`` is :meth:`deliver` (what the link hands over by now), the MPC's
    :meth:`tick` when one is due, :meth:`sample` (odometry leaving the drone) and
    :meth:`physics`, in that order.
    """

    def __init__(self, cfg, model, optimizer):
        self.cfg, self.model, self.optimizer = cfg, model, optimizer
        self.ncfg = optimizer.cfg
        self.ctl = EdgeController(model, self.ncfg, MpcConfig.from_dict(cfg.mpc), _estimator(cfg), optimizer)
        self.core = self.ctl.core
        self.traj = TrajectoryConfig.from_dict(cfg.trajectory)
        self.shape = make_shape(self.traj)
        throws = _throws(cfg, self.shape, model.gravity)
        self.plant = _make_plant(cfg, model, self.shape(0.0)[0], throws)
        # the sim plant flies its balls itself; the model plant's are stepped here
        self.balls = getattr(self.plant, "balls", None) or (make_balls(throws, 0.0, model.gravity) if throws else [])
        self.closest = {}
        self.obstacle_log = []
        self.events, self.order = [], 0
        self.odom_every = max(1, int(round(1.0 / (cfg.odom_rate * self.plant.dt))))
        self.truth_t, self.truth_p = [], []
        self.log = {k: [] for k in ("t", "p", "ref", "u", "mode", "viol", "solve", "cpu", "d", "yaw")}
        self.preds = []                      # (target time, predicted position)
        self.worst_pen, self.min_dist, self.diverged = 0.0, math.inf, False

    def push(self, t, kind, payload):
        self.order += 1
        heapq.heappush(self.events, (t, self.order, kind, payload))

    def deliver(self, t):
        """Deliveries due by ``t``, in time order."""
        Ts, ctl = self.ncfg.Ts, self.ctl
        while self.events and self.events[0][0] <= t + 1e-12:
            te, _, kind, pl = heapq.heappop(self.events)
            if kind == "cmd":               # a command lands on the drone
                self.plant.apply(pl[2], te, pl[3])
                self.push(te + self.cfg.delay_up, "loopback", pl[:3])
            elif kind == "loopback":
                seq, stamp, u = pl
                ctl.on_loopback(te, seq, stamp, u, Ts)
            elif kind == "odom":
                uav, obs = pl
                pu = ctl.on_odometry(te, uav, obs)
                if obs and pu is not None:
                    self._log_obstacles(te)
                if pu is not None and pu.active and pu.tau > 0:
                    self.preds.append((pu.measurement_stamp + pu.tau, pu.x[0:3].copy()))
                if pu is not None:
                    self.log["d"].append((te, pu.disturbance.copy()))

    def tick(self, now):
        """The MPC's step, run at ``now``; False when the flight diverged."""
        cfg, Ts = self.cfg, self.ncfg.Ts
        P, V, A = sample_horizon(self.shape, now, Ts, self.traj.points(self.ncfg))  # as the generator publishes
        cmd = self.ctl.step(now, ReferenceInput(now, Ts, P, V, A))
        res = self.ctl.last_result
        if res is not None:
            self.log["solve"].append(res.solve_time)
            self.log["cpu"].append(res.cpu_time)
        if cmd is None:
            return True
        u, mode, seq = cmd.u, cmd.mode, cmd.seq
        delay = cfg.delay_down + (res.solve_time if cfg.solve_time_as_delay and res is not None else 0.0)
        self.push(now + delay, "cmd", (seq, now, u, cmd.yaw_rate))
        x = self.plant.truth()
        ref = self.shape(now)[0]
        for k, v in (("t", now), ("p", x[0:3]), ("ref", ref), ("u", u), ("mode", mode),
                     ("viol", res.obstacle_violation if res is not None else 0.0), ("yaw", self.plant.true_yaw())):
            self.log[k].append(v)
        err = np.linalg.norm(x[0:3] - ref)
        if not (np.all(np.isfinite(x)) and err < UNSTABLE_ERROR) and now > cfg.settle:
            self.diverged = True
        return not self.diverged

    def _log_obstacles(self, te):
        """What the estimator predicted of every ball after this odometry (the mpc's obstacles)."""
        for p in self.ctl.last_obstacles:
            st = p.state
            self.obstacle_log.append((te, p.id, st.measurement_stamp + st.tau, st.x[0], st.x[1], st.x[2],
                                      float(bool(st.active)), p.samples, p.position_sigma, float(p.track == "ended")))

    def ball_at(self, t):
        """[(active, position, velocity)] of every ball at ``t`` (empty without balls)."""
        if self.cfg.plant != "sim":
            for b in self.balls:
                b.update(t)
        return [(b.active, np.array(b.position), np.array(b.velocity)) for b in self.balls]

    def sample(self, t, step, balls):
        """Odometry sampled now leaves for the edge (the UAV's, and every ball's with it)."""
        sim = self.cfg.plant == "sim"
        sample = self.plant.odometry(t) if sim or step % self.odom_every == 0 else None
        if sample is None:
            return
        obs = None
        if balls:
            obs = self.plant.ball_samples if sim else \
                {i: OdometrySample(t, bp, bv, 0.0, 0.0, 0.0, active) for i, (active, bp, bv) in enumerate(balls)}
        self.push(t + self.cfg.delay_up, "odom", (sample, obs))

    def physics(self, t, balls):
        """Record the truth (and the true distance to each ball, per throw), then step the plant."""
        x = self.plant.truth()
        self.truth_t.append(t)
        self.truth_p.append(x[0:3])
        for i, (active, bp, _bv) in enumerate(balls):
            if not active:
                continue
            d = float(np.linalg.norm(bp - x[0:3]))
            key = (i, self.balls[i].launches)
            if d < self.closest.get(key, (math.inf,))[0]:
                self.closest[key] = (d, t)
            self.min_dist = min(self.min_dist, d)
            self.worst_pen = max(self.worst_pen, self.ncfg.r_s + self.ncfg.r_d - d)
        self.plant.step()


def run(cfg, model=None, optimizer=None):
    """Fly ``cfg.duration`` seconds; returns a LoopResult. ``optimizer`` may be shared between runs
    (it is reset; its NMPC configuration is then the one flown, ``cfg.nmpc`` is not read)."""
    model = model or ModelParams()
    if optimizer is None:
        optimizer = NmpcOptimizer(NmpcConfig.from_dict(cfg.nmpc), model, cfg.solver, cfg.solver_options)
    else:
        optimizer.reset()
    f = _Flight(cfg, model, optimizer)
    dt = f.plant.dt
    for step in range(int(round(cfg.duration / dt)) + 1):
        t = step * dt
        f.deliver(t)
        if f.ctl.ready(t) and not f.tick(t):
            break
        balls = f.ball_at(t)
        f.sample(t, step, balls)
        f.physics(t, balls)
    return _result(f)


def _result(f):
    """The LoopResult of a finished flight: time series and the metrics the benchmarks print."""
    cfg, ncfg, log = f.cfg, f.ncfg, f.log
    truth_t, truth_p, preds, worst_pen, min_dist, diverged = f.truth_t, f.truth_p, f.preds, f.worst_pen, \
        f.min_dist, f.diverged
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
        "mean_height_error": float(np.mean(pos[m, 2] - ref[m, 2])) if np.any(m) else math.nan,
        "max_error": float(err[m].max()) if np.any(m) else math.nan,
        "diverged": bool(diverged),
        "solve_p50": pct(50), "solve_p95": pct(95), "solve_p99": pct(99),
        "solve_max": float(solve.max()) if solve.size else math.nan,
        "solves": int(solve.size),
        "cpu_p50": float(np.median(log["cpu"])) if log["cpu"] else math.nan,
        "failures": int(np.sum(~np.isin(modes, SOLVED_MODES))),
        "true_penetration": float(max(0.0, worst_pen)),
        "min_obstacle_distance": float(min_dist),
        "predicted_violation": float(np.max(log["viol"])) if log["viol"] else 0.0,
        "bound_excess": bound_excess, "rate_excess": rate_excess,
        "estimation_rms": float(np.sqrt(np.mean(est_err ** 2))) if est_err.size else math.nan,
    }
    counters = f.ctl.counters()
    d = np.array([[te] + list(dv) for te, dv in log["d"]]).reshape(-1, 4)
    if len(d):
        metrics["disturbance_final"] = d[-1, 1:].tolist()
    return LoopResult(t, pos, ref, U, modes, solve, np.array(log["viol"]), est_err, metrics, counters, d,
                      np.array(f.obstacle_log, dtype=float).reshape(-1, len(OBSTACLE_COLUMNS)), dict(f.closest),
                      np.array(log["yaw"]))
