"""The edge graph as one object, for other simulators and notebooks (ROS-free).

``EdgeController.from_config()`` builds, from the shipped YAML exactly as the launch files
load it (config_files.shipped), what the pods chain over ROS: the state estimator
(delay estimate, disturbance observer, predictor), the MPC core and the optimizer. A caller
feeds it what the edge would receive and asks for a command every Ts:

    ctl = EdgeController.from_config()
    ctl.on_odometry(t, sample)          # an OdometrySample that reached the edge at t [s]
    ctl.on_loopback(t, seq, stamp)      # the drone applied command seq (stamped ``stamp``)
    cmd = ctl.step(t, reference)        # Command(u, mode, seq, stamp, health) or None (nothing yet)

Times are edge-clock seconds. ``reference`` is a ReferenceInput, or positions only: an (M, 3)
array of points Ts apart starting at t (velocities and accelerations are then derived by
finite differences), or a single point (3,) to hold. :meth:`ready` says when the MPC pod would
step: on the Ts grid, after waiting up to ``mpc.wait_for_state`` for a fresh prediction (the
pod's StepClock), so a caller that asks at every plant step gets the pods' timing.
"""
import collections

import numpy as np

from paced5g_control import config_files
from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.mpc_core import MpcCore, ReferenceInput, state_input
from paced5g_control.mpc_schedule import StepClock
from paced5g_control.obstacle_selection import ObstacleInput, ObstacleSet
from paced5g_control.odometry import sample_problem
from paced5g_control.params import EstimatorConfig, ModelParams, MpcConfig, NmpcConfig, typed
from paced5g_control.solver_guard import NmpcOptimizer

Command = collections.namedtuple("Command", "u mode seq stamp health yaw_rate")
Command.__new__.__defaults__ = (0.0,)
Command.__doc__ = ("A command to send: u = [F N, phi_d rad, theta_d rad] (finite, inside every bound; the tilt "
                   "world-frame: rotate it into the drone's heading, paced5g_msgs.crazyflie_cmd), mode "
                   "(paced5g_msgs.modes), seq, stamp [s edge] (when it was computed), health "
                   "(paced5g_msgs.modes.HEALTH_*: an onboard arbiter does not fly a BLIND one), yaw_rate "
                   "[rad/s, ENU] of the yaw hold (paced5g_control.yaw_hold).")


def positions_reference(t, positions, dt):
    """A ReferenceInput from positions only: (M, 3) points ``dt`` apart from ``t`` (velocity and
    acceleration by central differences), or one point (3,) held (zero velocity)."""
    P = np.asarray(positions, dtype=float)
    if P.ndim == 1:
        P = np.tile(P.reshape(1, 3), (2, 1))
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise ValueError("positions must be (3,) or (M >= 2, 3), got shape %r" % (P.shape,))
    V = np.gradient(P, dt, axis=0)
    A = np.gradient(V, dt, axis=0) if P.shape[0] >= 3 else np.zeros_like(P)
    return ReferenceInput(float(t), float(dt), P, V, A)


class EdgeController:
    """State estimator + MPC core + optimizer, chained as the pods chain them."""

    def __init__(self, model=None, nmpc=None, mpc=None, estimator=None, optimizer=None):
        """Typed sets or their mappings (None: defaults = the shipped files); ``optimizer``: an
        NmpcOptimizer to use (it is reset), or None for the default back-end without code
        generation (:meth:`from_config` builds the shipped one)."""
        self.model = typed(ModelParams, model)
        self.nmpc = typed(NmpcConfig, nmpc)
        self.mpc_cfg = typed(MpcConfig, mpc)
        self.estimator = StateEstimatorCore(self.model, typed(EstimatorConfig, estimator), self.nmpc)
        self.core = MpcCore(self.mpc_cfg, self.nmpc, self.model)
        if optimizer is None:
            optimizer = NmpcOptimizer(self.nmpc, self.model)
        else:
            optimizer.reset()
        self.optimizer = optimizer
        self._clock = None             # the pod's StepClock, started at the first ready() or step()
        self._fresh = False            # a prediction arrived since the step's window opened
        self.last_result = None        # the optimizer's MpcResult of the last step (None: no call)
        self.last_obstacles = []       # the ObstaclePredictions of the last accepted odometry

    @classmethod
    def from_config(cls, directory=None, solver=None, cache=None, overrides=None):
        """The controller the launch files start: every section from the shipped files (or
        ``directory``), ``overrides`` {section: {key: value}} on top (what a launch arg or a
        ConfigMap patch would change), the optimizer's chosen back-end with its options."""
        raw = config_files.raw_sections(directory)
        for section, values in (overrides or {}).items():
            raw[section] = _merged(raw.get(section, {}), values)
        cfg = config_files.from_sections(raw)
        cfg.mpc.check_with(cfg.nmpc)
        name = solver or cfg.optimizer.solver
        opt = NmpcOptimizer(cfg.nmpc, cfg.uav_model, name, cfg.optimizer.options(name), cache)
        return cls(cfg.uav_model, cfg.nmpc, cfg.mpc, cfg.state_estimator, opt)

    # --- what reaches the edge ----------------------------------------------------------------
    def on_odometry(self, t, sample, obstacle=None):
        """The UAV's OdometrySample (and optionally the balls') reached the edge at ``t``: the
        estimator predicts at once and the MPC keeps the predictions (the UAV's and every
        ball's track), as the state_estimator pod publishes on every accepted odometry.
        ``obstacle``: one ball's OdometrySample (id 0) or a mapping {id: OdometrySample}, the
        ``obstacle_<id>`` streams. Returns the UAV Prediction (None: rejected)."""
        balls = {} if obstacle is None else obstacle if isinstance(obstacle, dict) else {0: obstacle}
        for i, ob in balls.items():
            why = sample_problem(ob)
            self.estimator.on_obstacle_odometry(None if why else ob, t, why, obstacle_id=i)
        why = sample_problem(sample)
        if not self.estimator.on_uav_odometry(None if why else sample, t, why):   # dropped and counted
            return None
        pu = self.estimator.predict_uav(t)
        if self.core.on_state(state_input(pu, t), t):
            self._fresh = True
        self.last_obstacles = self.estimator.predict_obstacles(t)   # what the mpc got (a bench judges it)
        self.core.on_obstacles(obstacle_set(self.last_obstacles, t), t)
        return pu

    def on_loopback(self, t, seq, stamp, u=None, duration=None):
        """Command ``seq`` (stamped ``stamp``) came back from the drone at ``t`` (cmd_old)."""
        sent = self.estimator.history.get(seq)
        if u is None:
            u = sent.u if sent is not None else self.model.hover_input()
        if duration is None:
            duration = sent.duration if sent is not None else self.nmpc.Ts
        return self.estimator.on_loopback(seq, stamp, u, duration, t)

    # --- the MPC's step -------------------------------------------------------------------------
    def ready(self, t):
        """True when the MPC pod would step at ``t``: a grid time has passed and either a fresh
        prediction arrived since or ``mpc.wait_for_state`` ran out."""
        earliest, latest = self._window(t)
        if t + 1e-12 < earliest:
            return False
        return self._fresh or t + 1e-12 >= latest

    def _window(self, t):
        if self._clock is None:
            self._clock = StepClock(self.nmpc.Ts, self.mpc_cfg.wait_for_state, t)
            self._fresh = False
        return self._clock.window()

    def step(self, t, reference):
        """One MPC step at ``t``: the command to send (None before the first solved one)."""
        if t + 1e-12 >= self._window(t)[0]:
            self._clock.stepped(t)         # the grid moves on (resynchronised after an overrun)
        self._fresh = False
        self.last_result = None
        if not isinstance(reference, ReferenceInput):
            reference = positions_reference(t, reference, self.nmpc.Ts)
        self.core.on_reference(reference, t)
        req, info = self.core.prepare(t)
        res = None
        if req is not None:
            res = self.last_result = self.optimizer.solve(req)
        elif not info["send"]:
            return None
        out = self.core.finish(res)
        if out.u is None:
            return None
        self.estimator.on_command(out.seq, t, out.u, self.nmpc.Ts, health=out.health)   # the pod's cmd_stamped
        return Command(out.u, out.mode, out.seq, t, out.health, self.core.yaw_rate_sent)

    # --- what happened ----------------------------------------------------------------------------
    @property
    def disturbance(self):
        """The observer's estimate d [m/s^2]."""
        return self.estimator.observer.d

    def counters(self):
        """The MPC core's, the optimizer's (``opt_``) and the estimator's (``est_``) counters."""
        out = dict(self.core.counters)
        out.update(("opt_" + k, v) for k, v in self.optimizer.counters.items())
        out.update(("est_" + k, v) for k, v in self.estimator.status().items())
        return out


def obstacle_set(predictions, made_at):
    """The ObstacleSet the mpc core takes of estimation_core.ObstaclePrediction's (what
    mpc_ros.obstacles_from_msg makes of the PredictedObstacles they are published as)."""
    return ObstacleSet(made_at, tuple(ObstacleInput(p.id, p.state.x, p.position_sigma, p.velocity_sigma,
                                                    bool(p.state.active)) for p in predictions))


def _merged(base, values):
    """``base`` with ``values`` laid over it, nested mappings merged key by key."""
    out = dict(base)
    for k, v in values.items():
        out[k] = _merged(out.get(k, {}), v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
