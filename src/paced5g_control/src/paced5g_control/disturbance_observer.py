"""Disturbance observer: the acceleration bias d the nominal model misses (ours, not the paper's).

Why: the model (model.py, eqs. 1-4) keeps the Crazyflie 2.0's nominal numbers, because nobody
weighs every airframe. A heavier drone, a weaker battery or wind then reads to the model as a
constant acceleration that it does not predict: the predictor integrates it over tau and the
NMPC, with nothing that integrates an offset away, flies a steady error (mostly in height).
Estimating d online and putting it into the model makes the MPC offset-free (the approach of
ethz-asl/mav_control_rw, whose NMPC runs with a Kalman-filter disturbance observer; see
docs/disturbance_observer.md for the derivation and the tuning).

The filter: per world axis an augmented-state Kalman filter on [p, v, d],

    p_dot = v,  v_dot = a_u - c v + d,  d_dot = w_d (random walk),

a_u the model's thrust acceleration F b3(phi, theta) / m - g e_z from the commands really applied
during the interval (the loop-backs say which, and for how long) and the MEASURED attitude (mean
of the interval's two samples), c the model's linear drag. The thrust is the commands' through
a first-order motor lag (``thrust_time_constant``, the nominal rotor's): without it, a thrust
step reads as a transient dip of d, and over a long loop delay the predictor turns that dip into
more thrust (d in the prediction grows the loop gain with tau: thrust chattered between its
bounds at 250 ms on the simulator before the lag was modelled). The axes decouple once a_u is given, so three 3-state
filters run side by side (numpy batch). The transition is the exact discretisation of that
linear system over each interval (odometry stamps need not be evenly spaced). Measured: the
odometry's position; its velocity only if ``velocity_noise`` > 0. Off by default, because a
motion-capture velocity is a low-passed finite difference of the positions: its lag (~13 ms for
the simulator's 20 Hz filter, docs/disturbance_observer.md) reads to the filter as a disturbance
of the order of lag x jerk / filter time, measured here at +-1.5 m/s^2 on a 1 m circle against
0.02 m/s^2 from the positions alone.

Guards (each counted in ``counters``):
- ``bound``: |d_i| is clipped to ``bound[i]``;
- frozen (d and its variance held, p and v still filtered, the Joseph form keeps the covariance
  right for the zeroed gain row) while the caller says the input is unknown or not ours (no
  fresh loop-back: link loss, onboard failsafe) or saturated (a thrust at its bounds may not be
  what the motors give: per-motor clipping; angles at their bounds do not matter, the attitude
  used is the measured one);
- reset at take-off: below ``ground_height`` the floor, not a disturbance, holds the drone: d is
  kept at 0 until it leaves;
- an interval longer than ``max_gap`` or not positive (stale, repeated or reordered stamps)
  re-initialises p and v from the measurement and keeps d: a gap is never learnt from;
- an innovation beyond ``gate`` sigmas is dropped (a mocap glitch); ``gate_resync`` in a row
  re-initialise p and v (so a real jump cannot lock the filter out).
"""
import collections
import math

import numpy as np

from paced5g_control.model import NX, thrust_acceleration
from paced5g_control.params import DisturbanceConfig, typed

STATES = ("off", "init", "active", "frozen", "ground")

def _spans(u):
    """``u`` as [(F [N], duration [s]), ...]; None for None; [] (invalid) when not finite or malformed."""
    if u is None:
        return None
    try:
        if len(u) == 3 and np.isscalar(u[0]):          # one command
            arr = np.asarray(u, dtype=float)
            return [(float(arr[0]), math.inf)] if np.all(np.isfinite(arr)) else []
        out = []
        for cmd, span in u:          # plain floats: numpy per command cost more than the filter
            vals = np.asarray(cmd, dtype=float).ravel().tolist()
            span = float(span)
            if len(vals) != 3 or not (all(math.isfinite(a) for a in vals) and math.isfinite(span) and span >= 0.0):
                return []
            out.append((vals[0], span))
        return out
    except (TypeError, ValueError):
        return []


Estimate = collections.namedtuple("Estimate", "d state stamp")
Estimate.__doc__ = "d ndarray(3) [m/s^2, world], state (one of STATES), stamp of the last sample used [s]."


def _transition(c, dt):
    """Exact discretisation of [p, v, d] with drag c over dt: (e1, e2, e^{-c dt}) of
    F = [[1, e1, e2], [0, e^{-c dt}, e1], [0, 0, 1]], whose column for d is also a_u's effect."""
    c = max(float(c), 1e-6)
    if c * dt < 1e-4:
        e1 = dt - 0.5 * c * dt * dt
        e2 = 0.5 * dt * dt - c * dt ** 3 / 6.0
    else:
        e1 = -math.expm1(-c * dt) / c           # (1 - e^{-c dt}) / c
        e2 = (dt - e1) / c                      # integral of e1 over the interval
    return e1, e2, math.exp(-c * dt)


def _mat_mul(A, B):
    return [[A[i][0] * B[0][j] + A[i][1] * B[1][j] + A[i][2] * B[2][j] for j in range(3)] for i in range(3)]


def _mat_mul_t(A, B):
    """A B^T."""
    return [[A[i][0] * B[j][0] + A[i][1] * B[j][1] + A[i][2] * B[j][2] for j in range(3)] for i in range(3)]


def _position_step(x, P, tr, a, z, r, q, freeze, gate2):
    """:func:`_axis_step` with the position alone measured (the shipped case, at 100 Hz), the
    predict written out on the six entries of the symmetric 3x3 (list-building cost more than
    the arithmetic)."""
    e1, e2, ec = tr
    p, v, d = x
    xp = [p + e1 * v + e2 * (d + a), ec * v + e1 * (d + a), d]
    (P00, P01, P02), (_, P11, P12), (_, _, P22) = P
    f01, f02 = P01 + e1 * P11 + e2 * P12, P02 + e1 * P12 + e2 * P22      # rows of F P
    f11, f12 = ec * P11 + e1 * P12, ec * P12 + e1 * P22
    Pp = ((P00 + e1 * P01 + e2 * P02) + e1 * f01 + e2 * f02, ec * f01 + e1 * f02, f02,
          ec * f11 + e1 * f12 + q[0], f12, P22 + q[1])
    return _position_update(xp, Pp, z, r, freeze, gate2, x, P)


def _position_update(xp, Pp, z, r, freeze, gate2, x, P):
    """_axis_step's update with the position alone measured (H = [1, 0, 0]), written out on the
    six entries (p00, p01, p02, p11, p12, p22) of the symmetric predicted covariance ``Pp``.
    Returns (x, P, gated) like _axis_step (the old x, P when gated)."""
    p00, p01, p02, p11, p12, p22 = Pp
    s = p00 + r
    y = z - xp[0]
    if gate2 > 0 and y * y / s > gate2:
        return x, P, True
    k0, k1, k2 = p00 / s, p01 / s, (0.0 if freeze else p02 / s)
    # Joseph form: (I - k H) P' (I - k H)^T + r k k^T; with a = 1 - k0 the rows of (I - k H) P' are
    # [a p0j], [p1j - k1 p0j], [p2j - k2 p0j]
    a = 1.0 - k0
    q00 = a * a * p00 + r * k0 * k0
    q01 = a * (p01 - k1 * p00) + r * k0 * k1
    q02 = a * (p02 - k2 * p00) + r * k0 * k2
    q11 = p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + r * k1 * k1
    q12 = p12 - k1 * p02 - k2 * p01 + k1 * k2 * p00 + r * k1 * k2
    q22 = p22 - 2.0 * k2 * p02 + k2 * k2 * p00 + r * k2 * k2
    return ([xp[0] + k0 * y, xp[1] + k1 * y, xp[2] + k2 * y],
            [[q00, q01, q02], [q01, q11, q12], [q02, q12, q22]], False)


def _axis_step(x, P, tr, a, z, R, q, freeze, gate2):
    """One predict + update of one axis' [p, v, d] (plain floats: numpy costs more per call on
    3x3 than the arithmetic). ``z``: measured [p] or [p, v]; ``R`` their variances; ``q``
    (velocity, d) process variances over the interval. Returns (x, P, gated)."""
    if len(z) == 1:
        return _position_step(x, P, tr, a, z[0], R[0], q, freeze, gate2)
    e1, e2, ec = tr
    p, v, d = x
    xp = [p + e1 * v + e2 * (d + a), ec * v + e1 * (d + a), d]
    # P' = F P F^T + Q with F = [[1, e1, e2], [0, ec, e1], [0, 0, 1]], written out
    FP = [[P[0][j] + e1 * P[1][j] + e2 * P[2][j] for j in range(3)],
          [ec * P[1][j] + e1 * P[2][j] for j in range(3)], list(P[2])]
    Pp = [[r[0] + e1 * r[1] + e2 * r[2], ec * r[1] + e1 * r[2], r[2]] for r in FP]
    Pp[1][1] += q[0]
    Pp[2][2] += q[1]
    s00, s01, s11 = Pp[0][0] + R[0], Pp[0][1], Pp[1][1] + R[1]
    det = s00 * s11 - s01 * s01
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det
    ys = (z[0] - xp[0], z[1] - xp[1])
    if gate2 > 0 and ys[0] * (i00 * ys[0] + i01 * ys[1]) + ys[1] * (i01 * ys[0] + i11 * ys[1]) > gate2:
        return x, P, True
    K = [[Pp[i][0] * i00 + Pp[i][1] * i01, Pp[i][0] * i01 + Pp[i][1] * i11] for i in range(3)]
    if freeze:
        K[2] = [0.0, 0.0]
    xn = [xp[i] + K[i][0] * ys[0] + K[i][1] * ys[1] for i in range(3)]
    # Joseph form, right for any gain (the frozen row included): (I - K H) P (I - K H)^T + K R K^T
    IKH = [[(1.0 if i == j else 0.0) - (K[i][j] if j < 2 else 0.0) for j in range(3)] for i in range(3)]
    Pn = _mat_mul_t(_mat_mul(IKH, Pp), IKH)
    r1 = R[1] if len(R) > 1 else 0.0
    for i in range(3):
        for j in range(3):
            Pn[i][j] += K[i][0] * K[j][0] * R[0] + K[i][1] * K[j][1] * r1
    Pn = [[0.5 * (Pn[i][j] + Pn[j][i]) for j in range(3)] for i in range(3)]
    return xn, Pn, False


class DisturbanceObserver:
    """d of the model from odometry and the commands applied (module docstring)."""

    COUNTERS = ("samples", "updates", "frozen_no_input", "frozen_saturated", "ground", "gap", "reordered",
                "gated", "resync", "bounded", "invalid", "resets")

    def __init__(self, model, cfg=None):
        self.model = model
        self.cfg = c = typed(DisturbanceConfig, cfg)
        self.enabled = c.enabled
        self.bound = np.asarray(c.bound, dtype=float)
        self.nz = 2 if c.velocity_noise > 0 else 1     # measured: p (and v)
        self.R = [c.position_noise ** 2, c.velocity_noise ** 2][:self.nz]
        self._drag = [float(v) for v in model.drag]
        self.counters = collections.OrderedDict((k, 0) for k in self.COUNTERS)
        self.reset()

    def count(self, key):
        self.counters[key] += 1

    # --- state ----------------------------------------------------------------------------------
    def reset(self):
        """Forget everything (d = 0): a new flight, a take-off."""
        self._x = [[0.0] * 3 for _ in range(3)]    # per axis [p, v, d]
        self._P = [[[0.0] * 3 for _ in range(3)] for _ in range(3)]
        self._last = None                          # (stamp, x_meas) of the last sample used
        self._thrust = None                        # the motors' lagged thrust at that sample [N]
        self._gated = 0
        self.state = "off" if not self.enabled else "init"
        self.stamp = math.nan
        self.counters["resets"] += 1

    @property
    def x(self):
        """Per axis [p, v, d] (3, 3), a copy."""
        return np.array(self._x)

    @property
    def P(self):
        """Per axis covariance of [p, v, d] (3, 3, 3), a copy."""
        return np.array(self._P)

    @property
    def d(self):
        """The estimate [m/s^2] (zeros when disabled, before any data and on the ground)."""
        return np.array([ax[2] for ax in self._x]) if self.enabled else np.zeros(3)

    def estimate(self):
        return Estimate(self.d, self.state, self.stamp)

    def _init_pv(self, x_meas, keep_d):
        c = self.cfg
        pv = c.velocity_noise ** 2 if self.nz == 2 else c.initial_velocity_std ** 2
        for i in range(3):
            d = self._x[i][2] if keep_d else 0.0
            pdd = self._P[i][2][2] if keep_d else c.initial_std ** 2
            self._x[i] = [float(x_meas[i]), float(x_meas[3 + i]), d]
            self._P[i] = [[c.position_noise ** 2, 0.0, 0.0], [0.0, pv, 0.0], [0.0, 0.0, pdd]]
        self._thrust = None

    # --- one sample -----------------------------------------------------------------------------
    def update(self, stamp, x_meas, u=None, saturated=False):
        """Odometry ``x_meas`` = [p, v, phi, theta] (8) taken at ``stamp`` [s, source clock], with
        ``u`` what the drone applied since the previous sample: one command [F, phi_d, theta_d] or
        the commands in order as [(u, duration [s]), ...] (the last one extended to the sample);
        None when unknown or not ours (onboard failsafe, no fresh loop-back). ``saturated``: a
        command sat at a bound. Returns the Estimate."""
        if not self.enabled:
            return self.estimate()
        self.count("samples")
        x_meas = np.asarray(x_meas, dtype=float).reshape(-1)
        stamp = float(stamp)
        spans = _spans(u)
        if x_meas.shape != (NX,) or not (np.all(np.isfinite(x_meas)) and math.isfinite(stamp)) \
                or (spans is not None and not spans):
            self.count("invalid")
            return self.estimate()
        c = self.cfg
        if x_meas[2] < c.ground_height:
            # on the floor: the floor carries the weight; take-off starts from d = 0
            if self.state != "ground":
                self.reset()
            self.state = "ground"
            self.count("ground")
            self._init_pv(x_meas, keep_d=False)
            self._last = (stamp, x_meas)
            self.stamp = stamp
            return self.estimate()
        if self._last is None or self.state in ("init", "ground"):   # first sample, or just taken off
            self._init_pv(x_meas, keep_d=False)
            self.state = "active"
            self._last = (stamp, x_meas)
            self.stamp = stamp
            return self.estimate()
        dt = stamp - self._last[0]
        if dt <= 0.0:
            self.count("reordered")       # the caller rejects these before; never learnt from
            return self.estimate()
        if dt > c.max_gap:
            self.count("gap")
            self._init_pv(x_meas, keep_d=True)
            self._last = (stamp, x_meas)
            self.stamp = stamp
            return self.estimate()
        freeze = spans is None or saturated
        if spans is None:
            self.count("frozen_no_input")
            spans = [(self.model.hover_input(self.d)[0], dt)]   # what the drone was most likely asked to do
        elif saturated:
            self.count("frozen_saturated")
        F = self._mean_thrust(spans, dt)
        prev = self._last[1]
        a0 = thrust_acceleration(F, prev[6], prev[7], self.model)
        a1 = thrust_acceleration(F, x_meas[6], x_meas[7], self.model)
        a_u = [0.5 * (u0 + u1) for u0, u1 in zip(a0, a1)]
        self._step(dt, a_u, x_meas, freeze)
        self._last = (stamp, x_meas)
        self.stamp = stamp
        self.state = "frozen" if freeze else "active"
        return self.estimate()

    def _mean_thrust(self, spans, dt):
        """Mean thrust [N] over the interval of the commands ``spans`` [(F, duration)] through the
        first-order motor lag, advancing the lagged thrust to the sample."""
        tau = self.cfg.thrust_time_constant
        f = spans[0][0] if self._thrust is None else self._thrust
        area, left = 0.0, dt
        for i, (fc, span) in enumerate(spans):
            h = left if i == len(spans) - 1 else min(span, left)
            if h <= 0.0:
                continue
            if tau > 0.0:
                a = math.exp(-h / tau)
                area += fc * h + (f - fc) * tau * (1.0 - a)
                f = fc + (f - fc) * a
            else:
                area += fc * h
                f = fc
            left -= h
        self._thrust = f
        return area / dt

    def _step(self, dt, a_u, x_meas, freeze):
        c = self.cfg
        q = (c.acceleration_noise ** 2 * dt, 0.0 if freeze else c.disturbance_noise ** 2 * dt)
        gate2 = c.gate ** 2 if c.gate > 0 else 0.0
        out = []
        for i in range(3):
            z = (float(x_meas[i]),) if self.nz == 1 else (float(x_meas[i]), float(x_meas[3 + i]))
            xi, Pi, gated = _axis_step(self._x[i], self._P[i], _transition(self._drag[i], dt), float(a_u[i]), z,
                                       self.R, q, freeze, gate2)
            if gated:   # one axis beyond the gate drops the whole sample
                self.count("gated")
                self._gated += 1
                if self._gated >= c.gate_resync:
                    self.count("resync")
                    self._init_pv(x_meas, keep_d=True)
                    self._gated = 0
                return
            out.append((xi, Pi))
        self._gated = 0
        bounded = False
        for i, (xi, Pi) in enumerate(out):
            b = self.bound[i]
            if xi[2] > b or xi[2] < -b:
                xi[2] = min(max(xi[2], -b), b)
                bounded = True
            self._x[i], self._P[i] = xi, Pi
        if bounded:
            self.count("bounded")
        if not freeze:
            self.count("updates")

    def status(self):
        out = dict(self.counters)
        out.update(state=self.state, d_x=float(self.d[0]), d_y=float(self.d[1]), d_z=float(self.d[2]))
        return out
