"""The reference in wall time: the shape pauses while the drone does not fly our commands and
is rejoined at bounded speed (ROS-free).

Only commands the drone actually flies are looped back (``cmd_old``), so no loop-back for
``pause_after`` [s] means the onboard failsafe or a link loss has the drone. Then the shape's
own clock (tau [s]) freezes at the last loop-back: the reference rests at the point it had then.
The first loop-back after that starts a rejoin: a straight line from the drone's position
(latest sane odometry, at most ``odometry_max_age`` old; else the frozen point) to the shape's
frozen point, with a raised-cosine speed profile (at most ``rejoin_speed`` [m/s] and
``rejoin_accel`` [m/s^2]; velocity and acceleration continuous), then the shape resumes with its
time rate r rising smoothly (3u^2 - 2u^3) from 0 to 1 over ``ramp_time``: p = S(tau),
v = S'(tau) r, a = S''(tau) r^2 + S'(tau) dr/dt. So the reference never moves faster than
max(rejoin_speed, the shape's speed) and is continuous at the end of a rejoin and of a ramp; it
steps only at the two events, back to the frozen point at a pause (the drone is not flying our
commands then) and to the drone's position at a rejoin. A pause during a rejoin or a ramp
freezes the same way, where the reference was at the last loop-back.

Start: as before, the shape starts at ``start(t)`` (the node's first ``start_on`` message) with
its take-off ``hold``, if the drone is unknown or within ``start_radius`` of the first point
horizontally and not above it (on the floor below it, or there). Otherwise the drone is flying
elsewhere (a restarted generator): the start is a rejoin to the point of the shape NEAREST the
drone (:func:`nearest_tau`: one lap after the hold on a ``NEAREST_STEP`` grid), skipping the
hold, then the rate ramp as after a pause. Until it knows where the drone is (an accepted
odometry, or ``odometry_wait`` after construction: the respawned tunnel may take seconds; the
mpc sends nothing without a reference and the onboard failsafe holds meanwhile) the clock is
not ``ready`` and the node publishes nothing, so a restarted generator never sends a far point;
before the start the reference rests at the first point, or where the drone was when it was
first seen away from it.

Odometry is "sane" by the state estimator's rules and ``limits`` (params.OdometryLimits, section
``state_estimator.limits``): finite, :func:`odometry.limit_problem` (volume, speed), and with a
stamp an :class:`odometry.StampGate` (late, future, out of order; each refusal counted), so the
queue a stalled link releases at once is not taken for the drone's position: freshness by
arrival alone would.

``pause: false`` is the old generator exactly: no pause, no rejoin, ready at once.

Times are seconds on one monotonic clock (the node: edge time since the node started).
"""
import math

import numpy as np

from paced5g_control.odometry import OdometrySample, StampGate, limit_problem
from paced5g_control.params import OdometryLimits, TrajectoryConfig, typed
from paced5g_control.trajectory import Circle, FigureEight, Hold, Waypoints, make_shape, sample_shape

IDLE, RUN, REJOIN, PAUSED = "idle", "run", "rejoin", "paused"
ODOMETRY_REFUSALS = ("non_finite", "outside_volume", "too_fast", "late", "future", "out_of_order")
COUNTERS = (("loopbacks", "odometry") + tuple("odometry_" + r for r in ODOMETRY_REFUSALS)
            + ("odometry_resyncs", "loopback_non_finite", "pauses", "rejoins", "start_rejoins"))
NEAREST_STEP = 0.02   # shape-time grid of the nearest-point search at a restart [s]


def lap(shape):
    """(start, length) [s] of the shape time one lap covers after a take-off hold: 2 pi / w for
    the circles and the eight, the listed duration for waypoints, 0 for a hover (or unknown)."""
    start = 0.0
    if isinstance(shape, Hold):
        start, shape = shape.hold, shape.shape
    if isinstance(shape, (Circle, FigureEight)) and shape.w > 0.0:
        return start, 2.0 * math.pi / shape.w
    if isinstance(shape, Waypoints):
        return start, float(shape.t[-1])
    return start, 0.0


def nearest_tau(shape, position, step=NEAREST_STEP):
    """The shape time of the shape's point nearest ``position`` [m] over one :func:`lap` (grid
    ``step``; the earliest of equals), and that distance [m]."""
    start, length = lap(shape)
    taus = start + np.arange(0.0, length + step / 2, step) if length > 0.0 else np.array([start])
    d = [float(np.linalg.norm(shape(tau)[0] - position)) for tau in taus]
    i = int(np.argmin(d))
    return float(taus[i]), d[i]


class RejoinProfile:
    """Straight line p0 -> p1 at rest at both ends; speed (1 - cos) up, cruise, (1 - cos) down.

    The peak speed is ``v_max`` unless the line is too short to reach it with ``a_max``; the
    acceleration is continuous and never exceeds ``a_max``.
    """

    def __init__(self, p0, p1, v_max, a_max):
        self.p0, self.p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
        d = self.p1 - self.p0
        self.length = float(np.linalg.norm(d))
        self.u = d / self.length if self.length > 1e-9 else np.zeros(3)
        self.v_peak = min(float(v_max), math.sqrt(2.0 * a_max * self.length / math.pi))
        self.t_acc = math.pi * self.v_peak / (2.0 * a_max)          # each of the two (1 - cos) phases
        self.t_cruise = max(self.length - self.v_peak * self.t_acc, 0.0) / self.v_peak if self.v_peak > 0 else 0.0
        self.duration = 2.0 * self.t_acc + self.t_cruise if self.length > 1e-9 else 0.0

    def _phase(self, t):
        """(distance, speed, acceleration) along the line at ``t`` in [0, t_acc]."""
        vp, ta = self.v_peak, self.t_acc
        w = math.pi / ta
        return 0.5 * vp * (t - math.sin(w * t) / w), 0.5 * vp * (1.0 - math.cos(w * t)), 0.5 * vp * w * math.sin(w * t)

    def __call__(self, t):
        """(p, v, a) at ``t`` [s] since the rejoin started (held at the ends)."""
        if t >= self.duration:
            return self.p1.copy(), np.zeros(3), np.zeros(3)
        t = max(t, 0.0)
        if t < self.t_acc:
            s, v, a = self._phase(t)
        elif t < self.t_acc + self.t_cruise:
            s, v, a = 0.5 * self.v_peak * self.t_acc + self.v_peak * (t - self.t_acc), self.v_peak, 0.0
        else:
            s, v, a = self._phase(self.duration - t)
            s, a = self.length - s, -a
        return self.p0 + s * self.u, v * self.u, a * self.u


def rate_ramp(e, ramp):
    """Shape time elapsed, rate r and dr/dt, ``e`` [s] after a resume whose rate rises from 0 to
    1 over ``ramp`` [s] (smoothstep: r and dr/dt continuous, dr/dt = 0 at both ends)."""
    e = max(e, 0.0)
    if ramp <= 0.0 or e >= ramp:
        return (e - 0.5 * ramp if ramp > 0.0 else e), 1.0, 0.0
    u = e / ramp
    return ramp * (u ** 3 - 0.5 * u ** 4), u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / ramp


def rate_ramps(e, ramp):
    """:func:`rate_ramp` for every elapsed time of the array ``e``: three arrays."""
    e = np.maximum(np.asarray(e, dtype=float), 0.0)
    if ramp <= 0.0:
        return e, np.ones_like(e), np.zeros_like(e)
    u = np.minimum(e / ramp, 1.0)
    done = e >= ramp
    d_tau = np.where(done, e - 0.5 * ramp, ramp * (u ** 3 - 0.5 * u ** 4))
    return d_tau, np.where(done, 1.0, u * u * (3.0 - 2.0 * u)), np.where(done, 0.0, 6.0 * u * (1.0 - u) / ramp)


class ReferenceClock:
    """Wall time -> reference (p, v, a) of a shape, paused and rejoined as the module says.

    Feed it ``start(t)``, ``on_loopback(t)``, ``on_odometry(t, p)``; call ``tick(t)`` before each
    ``sample_horizon(t, dt, n)`` (the composite sampled forward assuming no further event).
    ``start``, ``on_loopback`` and ``tick`` return a short text when the phase changed (for the log).
    """

    def __init__(self, cfg=None, shape=None, t=0.0, limits=None):
        self.cfg = typed(TrajectoryConfig, cfg)
        self.limits = typed(OdometryLimits, limits)   # the state estimator's (state_estimator.limits)
        self._gate = StampGate(self.limits)
        self.shape = shape if shape is not None else make_shape(self.cfg)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.phase = IDLE
        self._created = float(t)
        self._odom = None                 # (arrival t, position) of the latest sane odometry
        self._last_loopback = None
        self._idle_point = None           # latched when first ready (None: the shape's first point)
        self._start_pending = None
        self._run = None                  # RUN: (t_r, tau_r, ramp); after a rejoin too
        self._rejoin = None               # REJOIN: (t_j, RejoinProfile, tau target)
        self._frozen = None               # PAUSED: (position, tau)
        self.first_point = self.shape(0.0)[0]

    # -- inputs -------------------------------------------------------------------------------
    def on_odometry(self, t, position, stamp=None, velocity=None):
        """An odometry that arrived at ``t``: position [m, world], its ``stamp`` [s, the drone's
        clock] and world ``velocity`` [m/s] if known. Refused (counted ``odometry_<reason>``):
        non-finite, :func:`limit_problem` under ``limits``, a stamp the StampGate refuses (late,
        future, out of order; its resync is accepted and counted ``odometry_resyncs``)."""
        p = np.asarray(position, dtype=float).reshape(3)
        v = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float).reshape(3)
        stamp_ok = stamp is None or math.isfinite(float(stamp))
        if not (math.isfinite(t) and stamp_ok and np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            self.counters["odometry_non_finite"] += 1
            return
        why = limit_problem(OdometrySample(stamp, p, v, 0.0, 0.0, 0.0, True), self.limits)
        if why is None and stamp is not None:
            why, resync = self._gate.check(stamp, t)
            if resync:
                self.counters["odometry_resyncs"] += 1
                why = None
        if why is not None:
            self.counters["odometry_" + why] += 1
            return
        self.counters["odometry"] += 1
        self._odom = (float(t), p)

    def on_loopback(self, t):
        """A cmd_old arrived at ``t``: the drone flew one of our commands. Ends a pause."""
        if not math.isfinite(t):
            self.counters["loopback_non_finite"] += 1
            return None
        self.counters["loopbacks"] += 1
        self._last_loopback = t if self._last_loopback is None else max(self._last_loopback, t)
        if self.phase != PAUSED or not self.cfg.pause:
            return None
        p, tau = self._frozen
        drone = self.drone_position(t)
        self._start_rejoin(t, drone if drone is not None else p, tau)
        self.counters["rejoins"] += 1
        return "loop-backs are back: rejoining the shape from %s over %.2f m" % (
            "the drone" if drone is not None else "the frozen point", self._rejoin[1].length)

    def start(self, t):
        """The shape's clock may start (the first ``start_on`` message, or the node's start)."""
        if self.phase != IDLE or self._start_pending is not None:
            return None
        self._start_pending = float(t)
        return self._try_start(t)

    def tick(self, t):
        """Advance to ``t``: a pending start, a pause once no loop-back came for pause_after."""
        msg = None
        if self.phase == IDLE:
            if self.ready(t) and self._idle_point is None:
                self._idle_point = self._latched_idle_point(t)
            msg = self._try_start(t)
        if not self.cfg.pause or self.phase not in (RUN, REJOIN):
            return msg
        if self.phase == REJOIN:
            t_j, line, tau = self._rejoin
            if self._last_loopback >= t_j + line.duration:   # a later freeze is on the shape
                self.phase, self._run, self._rejoin = RUN, (t_j + line.duration, tau, self.cfg.ramp_time), None
                msg = "rejoined the shape at tau = %.2f s: its rate ramps up over %.1f s" % (tau, self.cfg.ramp_time)
        if t - self._last_loopback <= self.cfg.pause_after:
            return msg
        t_f = self._last_loopback
        p, _, _, tau = self._at(t_f, 0.0)
        self._frozen = (p, tau)
        self.phase, self._run, self._rejoin = PAUSED, None, None
        self.counters["pauses"] += 1
        return "no loop-back for %.2f s: the shape pauses at tau = %.2f s" % (t - t_f, tau)

    # -- outputs ------------------------------------------------------------------------------
    def ready(self, t):
        """Whether to publish: the drone's position is known, or odometry_wait has passed."""
        return (not self.cfg.pause) or self._odom is not None or t - self._created >= self.cfg.odometry_wait

    def drone_position(self, t):
        """The latest sane odometry position if it arrived within odometry_max_age, else None."""
        if self._odom is None or t - self._odom[0] > self.cfg.odometry_max_age:
            return None
        return self._odom[1].copy()

    def reference(self, t):
        """(p, v, a) at ``t`` assuming no further event."""
        return self._at(t, 0.0)[:3]

    def sample_horizon(self, t0, dt, n):
        """``n + 1`` points at t0, t0 + dt, ... as three (n+1, 3) arrays (trajectory.sample_horizon).

        :meth:`_at` for every point, with the shape evaluated once for the whole array
        (trajectory.sample_shape): the generator's 30 Hz work."""
        hs = np.arange(n + 1) * dt
        if self.phase in (IDLE, PAUSED):
            p = self._at(t0, 0.0)[0]
            return np.tile(p, (n + 1, 1)), np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
        if self.phase == REJOIN:
            t_j, line, tau = self._rejoin
            on_line = (t0 - t_j) + hs < line.duration
            t_r, tau_r, ramp = t_j + line.duration, tau, self.cfg.ramp_time
        else:
            on_line = None
            t_r, tau_r, ramp = self._run
        d_tau, r, r_dot = rate_ramps((t0 - t_r) + hs, ramp)
        P, V, A = sample_shape(self.shape, tau_r + d_tau)
        if ramp > 0.0:
            V, A = V * r[:, None], A * (r * r)[:, None] + V * r_dot[:, None]
        if on_line is not None and on_line.any():
            for i in np.flatnonzero(on_line):
                P[i], V[i], A[i] = line((t0 - t_j) + hs[i])
        return P, V, A

    # -- internals ----------------------------------------------------------------------------
    def _at(self, t, h):
        """(p, v, a, tau) at t + h; tau is the shape time there (a rejoin's: its target's)."""
        if self.phase == IDLE:
            p = self.first_point if self._idle_point is None else self._idle_point
            return p.copy(), np.zeros(3), np.zeros(3), 0.0
        if self.phase == PAUSED:
            return self._frozen[0].copy(), np.zeros(3), np.zeros(3), self._frozen[1]
        if self.phase == REJOIN:
            t_j, line, tau = self._rejoin
            e = (t - t_j) + h
            if e < line.duration:
                p, v, a = line(e)
                return p, v, a, tau
            t_r, tau_r, ramp = t_j + line.duration, tau, self.cfg.ramp_time
        else:
            t_r, tau_r, ramp = self._run
        d_tau, r, r_dot = rate_ramp((t - t_r) + h, ramp)
        tau = tau_r + d_tau
        p, v, a = self.shape(tau)
        if ramp > 0.0 and r < 1.0:
            v, a = v * r, a * (r * r) + v * r_dot
        return p, v, a, tau

    def _near_first_point(self, p):
        d = p - self.first_point
        return math.hypot(d[0], d[1]) <= self.cfg.start_radius and d[2] <= self.cfg.start_radius

    def _latched_idle_point(self, t):
        drone = self.drone_position(t) if self.cfg.pause else None
        return drone if drone is not None and not self._near_first_point(drone) else self.first_point

    def _try_start(self, t):
        """Start at ``t`` if a start is pending and the clock is ready (a start that came before
        the drone's position was known takes effect at the first tick that knows it)."""
        if self._start_pending is None or not self.ready(t):
            return None
        self._start_pending = None
        self._last_loopback = t if self._last_loopback is None else max(self._last_loopback, t)
        drone = self.drone_position(t) if self.cfg.pause else None
        if drone is None or self._near_first_point(drone):
            self.phase, self._run = RUN, (t, 0.0, 0.0)
            return "the shape's clock starts (hold %.1f s)" % self.cfg.hold
        tau, _ = nearest_tau(self.shape, drone)
        self._start_rejoin(t, drone, tau)
        self.counters["start_rejoins"] += 1
        return ("the drone is flying away from the first point: rejoining the shape's nearest point (tau = %.2f s, "
                "%.2f m) at bounded speed, then the shape (no take-off hold)" % (tau, self._rejoin[1].length))

    def _start_rejoin(self, t, p0, tau):
        line = RejoinProfile(p0, self.shape(tau)[0], self.cfg.rejoin_speed, self.cfg.rejoin_accel)
        self.phase, self._rejoin, self._run = REJOIN, (float(t), line, tau), None
