"""Motion-capture poses to the project's odometry (ROS-free core of ``nodes/mocap_to_odometry``).

A mocap bridge gives poses only (vicon_bridge: TransformStamped; mocap_optitrack and
motion_capture_tracking: PoseStamped), at a rate that is nominal at best: frames go missing
(occlusions, network), stamps jitter, and some bridges repeat the last pose while the body is
lost (docs/sources.md#mocap-bridges). Velocity from differences of consecutive positions divided by the nominal period turns
each of those into a spike (an occluded 100 ms reads as an 11x velocity). So the velocity comes
from a constant-velocity Kalman filter per world axis on the *stamps* (with gravity as a known
input for a ball): a gap only widens the prediction, a stamp error is part of the measurement
noise (``stamp_noise`` x the speed), and a pose the filter finds implausible is gated.

Rules (counted in :attr:`MocapOdometry.counts`, never raised):

- refused: non-finite values (``non_finite``), a quaternion far from unit norm, a zero one
  included (``bad_quaternion``), a stamp equal to the last accepted (``duplicate``), older
  (``out_of_order``), later than its own arrival by more than ``future_tolerance`` (``future``),
  a pose bit-for-bit equal to the last one under a newer stamp (``frozen``: a bridge holding
  its last frame), an innovation beyond the gate (``outlier``);
- re-initialised: after ``max_gap`` without an accepted pose (``reinit_gap``), after
  ``max_outliers`` gated poses in a row (``reinit_outliers``: the body did move), and when every
  pose has been refused for its stamp for ``max_gap`` of arrival time (``resync``: the source's
  clock stepped back); the velocity is then unknown until its standard deviation falls below
  ``max_velocity_sigma`` (the second pose): such poses are not published (``velocity_unknown``).
  Not publishing is how the failsafe and the edge see it: both already treat a silent odometry
  stream as stale (failsafe ``odom_timeout``, mpc ``state_max_age``), whereas a zero velocity
  flagged only in a covariance is flown on by any reader that ignores the covariance;
- a ball not seen for ``ball_timeout`` is published inactive (``pose.covariance[0] = -1``, its
  last position) at ``inactive_rate`` by :meth:`MocapOdometry.poll`, as it is before its first pose.

Output (:class:`OdometryOut`) follows docs/interfaces.md: frame "world", child "uav" or
"obstacle_<i>", twist in the child frame (the UAV's body: the world velocity rotated by the
measured attitude; a ball has identity orientation, so its twist is the world velocity).
"""
import collections
import math
from dataclasses import dataclass

from paced5g_msgs.params import Params
from paced5g_msgs.rotations import QUATERNION_NORM_TOL, rotate_to_body

BODIES = ("uav", "ball")
INPUTS = ("transform", "pose")

OdometryOut = collections.namedtuple(
    "OdometryOut", "stamp child position orientation velocity position_var orientation_var velocity_cov active")
OdometryOut.__doc__ = ("One odometry to publish: stamp [s, source clock], child_frame_id, position (3) [m, world], "
                       "orientation (x, y, z, w), velocity (3) [m/s, child frame], position_var (3) [m^2], "
                       "orientation_var [rad^2], velocity_cov (9, row-major, child frame) [m^2/s^2], active.")

COUNTERS = ("received", "published", "non_finite", "bad_quaternion", "duplicate", "out_of_order", "future", "frozen",
            "outlier", "reinit_gap", "reinit_outliers", "resync", "velocity_unknown", "timeouts", "inactive_published")


@dataclass
class MocapOdometryParams(Params):
    """One tracked object (one node instance): config/mocap_to_odometry.yaml, keyed by node name."""

    SECTION = "mocap_to_odometry"

    body: str = "uav"                 # uav | ball
    index: int = 0                    # ball: child_frame_id obstacle_<index>
    input_type: str = "transform"     # transform (vicon_bridge) | pose (PoseStamped bridges)
    input_topic: str = ""             # "": vicon/<child>/<child> (transform) or mocap/<child>/pose (pose)
    position_noise: float = 0.0003    # std of a measured coordinate [m]
    stamp_noise: float = 0.0005       # std of a stamp's error against the capture time [s]
    acceleration_noise: float = 0.3   # white acceleration of the CV model [m/s^2/sqrt(s)]
    gravity: float = 9.81             # ball: known acceleration -gravity along z [m/s^2]
    init_velocity_sigma: float = 2.0  # velocity std at (re-)initialisation [m/s]
    max_velocity_sigma: float = 0.1   # above: velocity unknown, the pose is not published [m/s]
    max_gap: float = 0.25             # longer without an accepted pose: re-initialise [s]
    ball_timeout: float = 0.3         # ball: not seen for this long -> inactive [s]
    inactive_rate: float = 20.0       # ball: inactive odometry rate [Hz]
    future_tolerance: float = 0.05    # a stamp later than its arrival by more is refused [s]
    gate: float = 36.0                # normalised innovation squared (3 axes) above: outlier
    max_outliers: int = 5             # this many outliers in a row: re-initialise
    orientation_noise: float = 0.001  # std of the measured attitude, into the covariance [rad]
    diagnostics_period: float = 1.0   # counters on `diagnostics` [s]

    def check(self):
        if self.body not in BODIES or self.input_type not in INPUTS:
            raise ValueError("mocap_to_odometry: body must be one of %s, input_type one of %s: %r"
                             % (BODIES, INPUTS, self))
        positive = ("position_noise", "acceleration_noise", "init_velocity_sigma", "max_velocity_sigma", "max_gap",
                    "ball_timeout", "inactive_rate", "gate", "diagnostics_period")
        if any(getattr(self, k) <= 0 for k in positive) or self.stamp_noise < 0 or self.future_tolerance < 0 \
                or self.orientation_noise < 0 or self.gravity < 0 or self.max_outliers < 1 or self.index < 0:
            raise ValueError("mocap_to_odometry: need %s > 0, stamp_noise, future_tolerance, orientation_noise, "
                             "gravity, index >= 0, max_outliers >= 1: %r" % (", ".join(positive), self))
        if self.ball_timeout < self.max_gap:
            raise ValueError("mocap_to_odometry: ball_timeout %g below max_gap %g" % (self.ball_timeout, self.max_gap))

    @property
    def child(self):
        return "uav" if self.body == "uav" else "obstacle_%d" % self.index

    @property
    def output_topic(self):
        return "uav/odometry" if self.body == "uav" else "obstacle/odometry"

    @property
    def topic(self):
        """The bridge's topic this instance reads."""
        if self.input_topic:
            return self.input_topic
        c = self.child
        return "vicon/%s/%s" % (c, c) if self.input_type == "transform" else "mocap/%s/pose" % c


class AxisFilter:
    """Constant-velocity Kalman filter of one world axis: state (p, v), measured p, known input u."""

    __slots__ = ("p", "v", "ppp", "ppv", "pvv")

    def __init__(self, z, r, velocity_var):
        self.p, self.v = z, 0.0
        self.ppp, self.ppv, self.pvv = r, 0.0, velocity_var

    def predict(self, dt, q2, u):
        self.p += dt * self.v + 0.5 * u * dt * dt
        self.v += u * dt
        dt2 = dt * dt
        self.ppp += dt * (2.0 * self.ppv + dt * self.pvv) + q2 * dt2 * dt / 3.0
        self.ppv += dt * self.pvv + q2 * dt2 / 2.0
        self.pvv += q2 * dt

    def innovation(self, z, r):
        """(innovation, its variance) of a measurement z with variance r."""
        return z - self.p, self.ppp + r

    def update(self, y, s):
        kp, kv = self.ppp / s, self.ppv / s
        self.p += kp * y
        self.v += kv * y
        ppp, ppv = self.ppp, self.ppv
        self.ppp = ppp - kp * ppp
        self.ppv = ppv - kp * ppv
        self.pvv -= kv * ppv


class MocapOdometry:
    """The filter and bookkeeping of one tracked object; one call per bridge message."""

    def __init__(self, params):
        self.p = params
        self.counts = dict.fromkeys(COUNTERS, 0)
        self._axes = None          # [AxisFilter] * 3 while tracking
        self._stamp = None         # of the last accepted pose [s, source clock]
        self._arrival = None       # its arrival [s, local clock]
        self._raw = None           # its (position, quaternion) as measured
        self._quat = (0.0, 0.0, 0.0, 1.0)
        self._outliers = 0
        self._refused_since = None  # arrival of the first stamp refusal of the current run
        self._lost = True          # ball: inactive (not seen yet, or timed out)
        self._last_out = None      # stamp of the last published odometry
        self._next_inactive = None
        self._q2 = params.acceleration_noise ** 2
        self._u = -params.gravity if params.body == "ball" else 0.0

    # --- input --------------------------------------------------------------------------------
    def on_pose(self, stamp, arrival, position, quaternion):
        """A bridge's pose: stamp [s, source clock], arrival [s, local clock], position (3) [m],
        quaternion (x, y, z, w). Returns the OdometryOut to publish, or None (counted why)."""
        c = self.counts
        c["received"] += 1
        try:
            vals = [float(stamp), float(arrival)] + [float(a) for a in position] + [float(a) for a in quaternion]
        except (TypeError, ValueError):
            c["non_finite"] += 1
            return None
        if len(vals) != 9 or not all(math.isfinite(a) for a in vals):
            c["non_finite"] += 1
            return None
        stamp, arrival, pos, q = vals[0], vals[1], tuple(vals[2:5]), tuple(vals[5:9])
        norm = math.sqrt(sum(a * a for a in q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            c["bad_quaternion"] += 1
            return None
        reason = self._stamp_problem(stamp, arrival)
        if reason is not None:
            c[reason] += 1
            # a bridge holding its last frame, stamp and all, is a lost body, not a clock that
            # stepped back: no resync (it would reinitialise and keep a lost ball "seen" forever)
            if reason == "future" or (pos, tuple(vals[5:9])) == self._raw or not self._resync_due(arrival):
                return None
            c["resync"] += 1
            self._axes = None
        self._refused_since = None
        if self._raw is not None and self._axes is not None and (pos, q) == self._raw:
            c["frozen"] += 1
            return None
        q = tuple(a / norm for a in q)
        if self._axes is not None and stamp - self._stamp > self.p.max_gap:
            c["reinit_gap"] += 1
            self._axes = None
        if self._axes is None or self._lost:
            self._init(pos)
        elif not self._filter(stamp - self._stamp, pos):
            return None
        self._stamp, self._arrival, self._quat, self._lost = stamp, arrival, q, False
        self._raw = (pos, tuple(vals[5:9]))
        return self._output()

    def _stamp_problem(self, stamp, arrival):
        if stamp > arrival + self.p.future_tolerance:
            return "future"
        if self._stamp is not None:
            if stamp == self._stamp:
                return "duplicate"
            if stamp < self._stamp:
                return "out_of_order"
        return None

    def _resync_due(self, arrival):
        """Stamp refusals for ``max_gap`` of arrival time in a row: the source clock stepped back."""
        if self._refused_since is None:
            self._refused_since = arrival
        return arrival - self._refused_since >= self.p.max_gap

    def _r(self, ax):
        """Measurement variance: the position noise plus the stamp error times the expected speed^2."""
        st = self.p.stamp_noise
        return self.p.position_noise ** 2 + (st * st * (ax.v * ax.v + ax.pvv) if st > 0 else 0.0)

    def _init(self, pos):
        r = self.p.position_noise ** 2
        self._axes = [AxisFilter(z, r, self.p.init_velocity_sigma ** 2) for z in pos]
        self._outliers = 0

    def _filter(self, dt, pos):
        """Predict over ``dt`` and update with ``pos``; False when gated (the state stays predicted
        only in a copy: a refused pose leaves the filter where the last accepted one put it)."""
        axes = self._axes
        pred = []
        for i, ax in enumerate(axes):
            a = AxisFilter(0.0, 0.0, 0.0)
            a.p, a.v, a.ppp, a.ppv, a.pvv = ax.p, ax.v, ax.ppp, ax.ppv, ax.pvv
            a.predict(dt, self._q2, self._u if i == 2 else 0.0)
            pred.append(a)
        inn = [a.innovation(z, self._r(a)) for a, z in zip(pred, pos)]
        nis = sum(y * y / s for y, s in inn)
        if nis > self.p.gate:
            self.counts["outlier"] += 1
            self._outliers += 1
            if self._outliers >= self.p.max_outliers:
                self.counts["reinit_outliers"] += 1
                self._init(pos)
                return True
            return False
        self._outliers = 0
        for a, (y, s) in zip(pred, inn):
            a.update(y, s)
        self._axes = pred
        return True

    # --- output -------------------------------------------------------------------------------
    def _output(self):
        axes, p = self._axes, self.p
        if max(a.pvv for a in axes) > p.max_velocity_sigma ** 2:
            self.counts["velocity_unknown"] += 1
            return None
        v_world = tuple(a.v for a in axes)
        if p.body == "uav":
            q = self._quat
            vel = rotate_to_body(q[0], q[1], q[2], q[3], v_world)
            cov = _rotated_covariance(q, [a.pvv for a in axes])
            ori_var = p.orientation_noise ** 2
        else:
            q, vel, ori_var = (0.0, 0.0, 0.0, 1.0), v_world, 0.0
            cov = [axes[i].pvv if i == j else 0.0 for i in range(3) for j in range(3)]
        self.counts["published"] += 1
        self._last_out = self._stamp
        return OdometryOut(self._stamp, p.child, tuple(a.p for a in axes), q, vel, tuple(a.ppp for a in axes),
                           ori_var, cov, True)

    def poll(self, now):
        """Called at ``inactive_rate`` or faster with the local time [s]: a ball unseen for
        ``ball_timeout`` (or never seen) returns an inactive OdometryOut when one is due; else None."""
        p = self.p
        if p.body != "ball":
            return None
        if not self._lost and now - self._arrival <= p.ball_timeout:
            return None
        if not self._lost:
            self._lost = True
            self.counts["timeouts"] += 1
            self._next_inactive = None
        if self._next_inactive is not None and now < self._next_inactive:
            return None
        self._next_inactive = now + 1.0 / p.inactive_rate
        # on the source clock, as the active ones: the last lag (arrival - stamp) carried on
        stamp = now if self._stamp is None else now - (self._arrival - self._stamp)
        if self._last_out is not None and stamp <= self._last_out:
            stamp = self._last_out + 1e-6
        self._last_out = stamp
        pos = (0.0, 0.0, 0.0) if self._axes is None else tuple(a.p for a in self._axes)
        self.counts["inactive_published"] += 1
        return OdometryOut(stamp, p.child, pos, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0,
                           [0.0] * 9, False)

    @property
    def tracking(self):
        """True while the filter holds a state whose velocity is known."""
        return (self._axes is not None and not self._lost
                and max(a.pvv for a in self._axes) <= self.p.max_velocity_sigma ** 2)

    def stale(self, now):
        """True when nothing was accepted for ``max_gap`` (local time)."""
        return self._arrival is None or now - self._arrival > self.p.max_gap

    def status(self, now):
        """(ok, message) for the diagnostics: a silent UAV is a WARN; an unseen ball is normal
        (not thrown yet, or landed) and reads "inactive"."""
        if not self.stale(now):
            return True, "tracking" if self.tracking else "velocity unknown"
        if self.p.body == "ball":
            return True, "inactive"
        return False, "no pose for more than %.2f s" % self.p.max_gap


def _rotated_covariance(q, diag):
    """R^T diag(d) R (row-major 9) for attitude q (x, y, z, w): a world-axis covariance in the body."""
    cols = [rotate_to_body(q[0], q[1], q[2], q[3], e) for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))]
    return [sum(d * c[i] * c[j] for d, c in zip(diag, cols)) for i in range(3) for j in range(3)]
