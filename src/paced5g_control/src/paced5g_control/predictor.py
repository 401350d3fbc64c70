"""State predictors: the UAV and obstacle state tau seconds after the latest odometry (ROS-free).

Equation numbers are those the paper's LaTeX source compiles to, with the label in brackets:
1-4 model (pos_dyn, phi_dyn, theta_dyn, control_mapping), 5 delay_est, 6 pos_est, 7 vel_est,
8 vel_est_fut_1, 9 vel_est_fut_2, 10 vel_est_fut_3, 11 pos_est_fut, 12 att_est,
13 phi_est_fut, 14 theta_est_fut, 15 obs_est_fut. (The issue text counts the roll/pitch pair as
12-13 and the obstacle as 13; the labels are unambiguous.)

Every predictor answers ``predict(x_meas, tau, inputs, d=None) -> x`` with
    x_meas  state [p (3), v (3), phi, theta] measured at time t_m (world frame; m, m/s, rad)
    tau     horizon [s] >= 0; the result estimates the state at t_m + tau
    inputs  the commands acting from t_m on, in order: a sequence of (u, duration) with
            u = [F N, phi_d rad, theta_d rad], duration [s]; the first is the command the drone
            was applying when the odometry was taken (see command_history.CommandHistory).
            Empty: nothing is known, the hover input (against gravity and d) is assumed.
    d       the disturbance observer's acceleration bias [m/s^2] (3,), None = 0 (model.py)

Predictors:
- ``NoPredictor`` ("none"): the measurement itself (the paper's "without estimator").
- ``PaperPredictor`` ("paper"): the paper's one-step estimator, eqs. 6-15 with its errors
  corrected, using only the first input.
- ``RolloutPredictor`` ("rollout", ours): RK4 integration of the model (eqs. 1-4) through the
  whole input sequence, each command for its own duration, the last one extended to reach tau.
"""
import math

import numpy as np

from paced5g_control.model import NU, NX, dynamics


def _check_state(x_meas, tau):
    """(x ndarray(NX), tau float) of a measured state and a horizon, or ValueError."""
    vals, tau = _check_state_floats(x_meas, tau)
    return np.array(vals), tau


def _check_inputs(inputs, params, d=None):
    """Inputs as a list of (u ndarray(3), duration float); hover when empty."""
    return [(np.array(u), span) for u, span in _check_inputs_floats(inputs, params, d)]


def _check_d(d):
    if d is None:
        return None
    d = np.array(d, dtype=float).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise ValueError("d must be 3 finite numbers, got %r" % (d,))
    return d


class NoPredictor:
    """Pass the measurement through unchanged (tau is ignored)."""

    name = "none"

    def __init__(self, params=None):
        self.params = params

    def predict(self, x_meas, tau, inputs=(), d=None):
        x, _ = _check_state(x_meas, tau)
        return x


class PaperPredictor:
    """The paper's estimator (eqs. 6-15), one implicit-Euler step of length tau, corrected.

    ``position_velocity`` picks the velocity of the position step (eq. 11):
    "old" (the paper's: the measured velocity), "new" (the predicted one, fully implicit) or
    "mean" (their average, the trapezoidal rule).
    """

    name = "paper"
    POSITION_VELOCITY = ("old", "new", "mean")

    def __init__(self, params, position_velocity="old"):
        if position_velocity not in self.POSITION_VELOCITY:
            raise ValueError("position_velocity must be one of %s" % (self.POSITION_VELOCITY,))
        self.params = params
        self.position_velocity = position_velocity

    def predict(self, x_meas, tau, inputs=(), d=None):
        x, tau = _check_state(x_meas, tau)
        d = _check_d(d)
        # Only the command being applied at the measurement, u(t - tau) in eqs. 10, 13, 14.
        u = _check_inputs(list(inputs)[:1], self.params, d)[0][0]
        if tau == 0.0:
            return x
        p = self.params
        # eqs. 6, 7, 12: p_hat(t) = p(t - tau) etc.: the hats at t are the measurements.
        pos, vel, phi, theta = x[0:3], x[3:6], x[6], x[7]
        drag = np.asarray(p.drag, dtype=float)
        # eq. 4: U(t - tau) = R(q) [0, 0, F]^T depends on the attitude; the measured one is used.
        # U/m + G is the model's acceleration (eq. 1) plus its drag term.
        free_acc = dynamics(x, u, p, d)[3:6] + drag * vel     # d (ours) adds to U/m + G
        # eqs. 8-10 corrected. The paper's eq. 10 writes the position p_hat(t) where the velocity
        # is meant and puts tau outside the bracket; the Euler step of eq. 1 with the drag taken
        # at t + tau (implicit, as the paper's (I + A tau)^-1 intends) and U at the measurement is
        #   v(t+tau) = (I + A tau)^-1 (v(t) + (U/m + G) tau), A diagonal so elementwise.
        vel_new = (vel + free_acc * tau) / (1.0 + drag * tau)
        # eq. 11: p(t+tau) = p(t) + v tau; the paper's v is the measured (old) velocity.
        v_pos = {"old": vel, "new": vel_new, "mean": 0.5 * (vel + vel_new)}[self.position_velocity]
        pos_new = pos + v_pos * tau
        # eqs. 13-14 corrected. The paper subtracts the command term and multiplies the whole
        # bracket by tau; the implicit Euler step of eqs. 2-3 is
        #   phi(t+tau) = (1 + tau/alpha)^-1 (phi(t) + K/alpha phi_d tau).
        phi_new = (phi + p.k_phi / p.alpha_phi * u[1] * tau) / (1.0 + tau / p.alpha_phi)
        theta_new = (theta + p.k_theta / p.alpha_theta * u[2] * tau) / (1.0 + tau / p.alpha_theta)
        return np.concatenate([pos_new, vel_new, [phi_new, theta_new]])


class RolloutPredictor:
    """Integrate eqs. 1-4 with RK4 through the commands in flight (steps of at most max_step).

    The same RK4 as model.integrate (equal to ~1e-15), written out on plain floats: numpy's
    per-call overhead on 8-vectors made the rollout the state estimator's largest cost (~400 us of
    its 100 Hz work; ~40 us this way, ``bench/bench_producers.py``)."""

    name = "rollout"

    def __init__(self, params, max_step=0.02):
        if not max_step > 0.0:
            raise ValueError("max_step must be positive")
        self.params = params
        self.max_step = float(max_step)
        self._f = _scalar_dynamics(params)

    def predict(self, x_meas, tau, inputs=(), d=None):
        x, tau = _check_state_floats(x_meas, tau)
        dx, dy, dz = (0.0, 0.0, 0.0) if d is None else _check_d(d).tolist()
        seq = _check_inputs_floats(inputs, self.params, d)
        remaining = tau
        last = len(seq) - 1
        f, max_step = self._f, self.max_step
        for i, (u, span) in enumerate(seq):
            if remaining <= 0.0:
                break
            step = remaining if i == last else min(span, remaining)  # the last one is extended
            if step > 0.0:
                n = max(1, int(math.ceil(step / max_step)))
                x = _rk4(f, x, u[0], u[1], u[2], dx, dy, dz, step / n, n)
            remaining -= step
        return np.array(x)


def _check_state_floats(x_meas, tau):
    """(x as a tuple of NX floats, tau) of a measured state and a horizon, or ValueError: the
    rollout computes on floats; :func:`_check_state` hands the same checks out as an array."""
    x = np.asarray(x_meas, dtype=float).reshape(-1)
    if x.shape != (NX,):
        raise ValueError("state must have %d entries, got %d" % (NX, x.size))
    vals = tuple(x.tolist())
    tau = float(tau)
    if not (math.isfinite(tau) and tau >= 0.0):
        raise ValueError("tau must be finite and >= 0, got %r" % (tau,))
    if not all(math.isfinite(a) for a in vals):
        raise ValueError("state is not finite: %r" % (x,))
    return vals, tau


def _check_inputs_floats(inputs, params, d=None):
    """Inputs as a list of (u tuple of 3 floats, duration float), hover when empty, or ValueError."""
    out = []
    for u, span in inputs:
        u = np.asarray(u, dtype=float).reshape(-1)
        span = float(span)
        vals = tuple(u.tolist())
        if len(vals) != NU or not all(math.isfinite(a) for a in vals) or not (math.isfinite(span) and span >= 0.0):
            raise ValueError("bad input (u=%r, duration=%r)" % (u, span))
        out.append((vals, span))
    return out or [(tuple(params.hover_input(d).tolist()), 0.0)]


def _scalar_dynamics(p):
    """model.dynamics for one state on floats, constants bound once: f(x, F, phi_d, theta_d, d)."""
    inv_m, g = 1.0 / p.mass, float(p.gravity)
    cx, cy, cz = (float(c) for c in p.drag)
    kp, ap, kt, at = float(p.k_phi), float(p.alpha_phi), float(p.k_theta), float(p.alpha_theta)
    sin, cos = math.sin, math.cos

    def f(vx, vy, vz, phi, theta, F, phi_d, theta_d, dx, dy, dz):
        a = F * inv_m
        cp = cos(phi)
        return (vx, vy, vz,
                a * cp * sin(theta) - cx * vx + dx,
                -a * sin(phi) - cy * vy + dy,
                a * cp * cos(theta) - g - cz * vz + dz,
                (kp * phi_d - phi) / ap,
                (kt * theta_d - theta) / at)
    return f


def _rk4(f, x, F, pd, td, dx, dy, dz, h, n):
    """``n`` classical RK4 steps of length ``h`` (model.rk4_step, term for term) with u, d held."""
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(n):
        x0, x1, x2, x3, x4, x5, x6, x7 = x
        k1 = f(x3, x4, x5, x6, x7, F, pd, td, dx, dy, dz)
        k2 = f(x3 + hh * k1[3], x4 + hh * k1[4], x5 + hh * k1[5], x6 + hh * k1[6], x7 + hh * k1[7],
               F, pd, td, dx, dy, dz)
        k3 = f(x3 + hh * k2[3], x4 + hh * k2[4], x5 + hh * k2[5], x6 + hh * k2[6], x7 + hh * k2[7],
               F, pd, td, dx, dy, dz)
        k4 = f(x3 + h * k3[3], x4 + h * k3[4], x5 + h * k3[5], x6 + h * k3[6], x7 + h * k3[7],
               F, pd, td, dx, dy, dz)
        x = (x0 + h6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]), x1 + h6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
             x2 + h6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]), x3 + h6 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
             x4 + h6 * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4]), x5 + h6 * (k1[5] + 2 * k2[5] + 2 * k3[5] + k4[5]),
             x6 + h6 * (k1[6] + 2 * k2[6] + 2 * k3[6] + k4[6]), x7 + h6 * (k1[7] + 2 * k2[7] + 2 * k3[7] + k4[7]))
    return x


PREDICTORS = {"none": NoPredictor, "paper": PaperPredictor, "rollout": RolloutPredictor}


def make_predictor(name, params, **kw):
    """Predictor by name ("none", "paper", "rollout"); ``kw`` go to its constructor."""
    try:
        cls = PREDICTORS[name]
    except KeyError:
        raise ValueError("predictor must be one of %s, got %r" % (sorted(PREDICTORS), name)) from None
    return cls(params, **kw)


def _check_obstacle(p, v, tau):
    p = np.array(p, dtype=float).reshape(3)
    v = np.array(v, dtype=float).reshape(3)
    tau = float(tau)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.isfinite(tau) and tau >= 0.0):
        raise ValueError("obstacle state and tau must be finite, tau >= 0")
    return p, v, tau


def predict_obstacle(p, v, tau, gravity=9.81):
    """The paper's obstacle predictor (eq. 15): one explicit Euler step under gravity.

    v(t+tau) = v(t) + G tau,  p(t+tau) = p(t) + v(t) tau. The paper writes p_dot^o(t) (no hat)
    in the position step and p*o in the text; what is meant, and implemented, is the measured
    velocity v(t) = p_dot^o(t - tau) of eq. 15's own hats. Position error: g tau^2 / 2 downward.
    """
    p, v, tau = _check_obstacle(p, v, tau)
    g = np.array([0.0, 0.0, -float(gravity)])
    return p + v * tau, v + g * tau


def predict_obstacle_ballistic(p, v, tau, gravity=9.81):
    """Exact free fall (the paper's assumption: gravity is the only force on the obstacle).

    p(t+tau) = p(t) + v tau + G tau^2 / 2,  v(t+tau) = v(t) + G tau.
    """
    p, v, tau = _check_obstacle(p, v, tau)
    g = np.array([0.0, 0.0, -float(gravity)])
    return p + v * tau + 0.5 * g * tau * tau, v + g * tau


OBSTACLE_MODELS = {"euler": predict_obstacle, "ballistic": predict_obstacle_ballistic}
