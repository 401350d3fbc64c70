"""Odometry (nav_msgs/Odometry-like) to numpy, with validity checks (ROS-free, duck-typed).

Conventions (docs/interfaces.md): ``twist.twist.linear`` is the velocity in ``child_frame_id``,
the body frame of the pose's orientation (nav_msgs' definition); the paper's estimator wants the
world-frame velocity, so :func:`odometry_from_msg` rotates it back with that orientation (a ball's
is the identity). The orientation is the body attitude quaternion, ZYX Euler (yaw, pitch, roll); an
obstacle with ``pose.covariance[0] < 0`` is inactive (a NaN there counts as inactive too).

Yaw: the MPC's model has none (its roll and pitch are a drone's at yaw 0), so :func:`state_vector`
gives the measured tilt as the model's angles (paced5g_msgs.rotations.tilt_to_world) and the yaw
travels on separately (PredictedState.yaw, the mpc's yaw hold).

The one place that says what an odometry may hold: :func:`odometry_from_msg` refuses NaN/inf and
a broken quaternion, :func:`sample_problem` the same for a sample built by a caller, and
:func:`limit_problem` what no flight produces (outside the flight volume, faster than
``max_speed``: a corrupt or mis-scaled source), with the ``state_estimator/limits`` of
config/estimator.yaml. The estimator core applies the last one to every sample it is given.
"""
import collections
import math

import numpy as np

from paced5g_msgs.rotations import QUATERNION_NORM_TOL, quaternion_to_euler_zyx, rotate_to_world, tilt_to_world

OdometrySample = collections.namedtuple("OdometrySample", "stamp position velocity roll pitch yaw active")
OdometrySample.__doc__ = ("One odometry: stamp [s, source clock], position [m] and WORLD velocity [m/s] "
                          "(ndarray(3)), roll, pitch, yaw [rad] (ZYX), active (bool).")


def stamp_to_sec(t):
    """A genpy/rospy Time (``to_sec``), or anything float() accepts, in seconds."""
    to_sec = getattr(t, "to_sec", None)
    return float(to_sec()) if to_sec is not None else float(t)


def odometry_from_msg(msg):
    """Convert a nav_msgs/Odometry-like message. Returns (OdometrySample, None) or (None, reason).

    Reasons: "non_finite" (a NaN/inf in stamp, position, velocity or orientation),
    "bad_quaternion" (norm off 1 by more than QUATERNION_NORM_TOL; a near-unit one is normalised).
    """
    pose, twist = msg.pose.pose, msg.twist.twist
    q = pose.orientation
    vals = [stamp_to_sec(msg.header.stamp), pose.position.x, pose.position.y, pose.position.z,
            twist.linear.x, twist.linear.y, twist.linear.z, q.x, q.y, q.z, q.w]
    vals = [float(a) for a in vals]
    if not all(math.isfinite(a) for a in vals):
        return None, "non_finite"
    stamp, qv = vals[0], vals[7:11]
    norm = math.sqrt(sum(a * a for a in qv))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        return None, "bad_quaternion"
    qx, qy, qz, qw = (a / norm for a in qv)
    roll, pitch, yaw = quaternion_to_euler_zyx(qx, qy, qz, qw)
    cov = getattr(msg.pose, "covariance", None)
    active = True if cov is None or len(cov) == 0 else bool(float(cov[0]) >= 0.0)
    velocity = np.array(rotate_to_world(qx, qy, qz, qw, vals[4:7]))   # twist: body frame -> world
    return OdometrySample(stamp, np.array(vals[1:4]), velocity, roll, pitch, yaw, active), None


def sample_problem(sample):
    """Why an OdometrySample built by a caller (not by :func:`odometry_from_msg`) is unusable, or
    None: "non_finite" for a NaN/inf stamp, position, velocity or angle."""
    vals = [sample.stamp, sample.roll, sample.pitch, sample.yaw]
    if not (all(math.isfinite(float(v)) for v in vals) and np.all(np.isfinite(sample.position))
            and np.all(np.isfinite(sample.velocity))):
        return "non_finite"
    return None


def limit_problem(sample, limits):
    """Why a finite OdometrySample is implausible under ``limits`` (params.OdometryLimits), or
    None: "outside_volume" (a position outside [volume_min, volume_max]) or "too_fast" (|v| above
    max_speed)."""
    if not inside_volume(sample.position, limits):
        return "outside_volume"
    vx, vy, vz = (float(a) for a in sample.velocity)
    if math.sqrt(vx * vx + vy * vy + vz * vz) > limits.max_speed:
        return "too_fast"
    return None


def inside_volume(position, limits):
    """True when ``position`` (3,) [m] lies in the flight volume of ``limits`` (finite too).
    On floats: called twice per 100 Hz odometry, where numpy's per-call cost dominated."""
    x, y, z = (float(a) for a in position)
    lo, hi = limits.volume_min, limits.volume_max
    return (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
            and lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2])


def state_vector(sample):
    """The model state x = [p, v, phi, theta] (ndarray(8)) of an OdometrySample: phi, theta the
    measured tilt as the model's angles at yaw 0 (equal to roll, pitch at yaw 0; the model has no
    yaw, which the mpc holds apart)."""
    roll, pitch = sample.roll, sample.pitch
    if sample.yaw:
        roll, pitch = tilt_to_world(roll, pitch, sample.yaw)
    return np.concatenate([sample.position, sample.velocity, [roll, pitch]])


class StampGate:
    """Time sanity of one odometry stream (UAV or obstacle): which stamps to accept, and the
    resynchronisation that keeps a refused stamp from locking out the genuine ones after it.

    ``lag = arrival - stamp`` is the uplink delay minus the clock offset: the same for every
    genuine sample but for jitter. :meth:`check` refuses

    - "out_of_order": a stamp not after the last accepted one (the predictor starts from the newest);
    - "future": (a) with a clock offset given, ``stamp - offset > arrival + future_tolerance``
      (measured after it arrived); (b) always, a lag below the smallest of the samples accepted
      in the last ``jump_window`` by more than ``jump_tolerance``: the stamp jumped ahead of them by
      more than the arrival gap allows. (Against the last accepted sample alone, a drop of the
      uplink delay by more than the tolerance on a reordering link would refuse every new
      sample: the tunnel drops the older ones still in flight.)

    - "late": a lag above the smallest of the last ``jump_window`` by more than ``late_tolerance``:
      measured long before it arrived, e.g. the queue a stalled link releases at once. The
      prediction starts from the newest odometry as if it had just been measured, so an old one
      would steer the drone from where it was seconds ago.

    No lock-out: when every sample has been refused for ``resync_after`` seconds while they kept
    coming (no gap above ``resync_after`` between two), the newest becomes the new baseline
    (``check`` returns resync True; the caller accepts it and counts it). Late samples take
    ``late_resync_after`` instead (a lasting rise of the uplink delay or a step back of the
    drone's clock): a released queue drains well within it and is refused whole.
    """

    def __init__(self, limits):
        self.limits = limits
        self.last_stamp = None      # of the last accepted sample [s source clock]
        self._lags = collections.deque()   # (arrival, lag) of accepted samples, lags increasing
        self._refused_since = None  # arrival of the first refused sample of the current episode
        self._last_refused = None
        self._all_late = True       # every refusal of the episode was "late"

    def check(self, stamp, arrival, offset=None):
        """Returns (reason, resync): (None, False) accepted; (reason, False) refused; (reason,
        True) refused but taken as the new baseline."""
        stamp, arrival = float(stamp), float(arrival)
        if not (math.isfinite(stamp) and math.isfinite(arrival)):
            return "non_finite", False      # never a baseline: a NaN would disable every comparison after it
        reason = self._problem(stamp, arrival, offset)
        if reason is None:
            self._accept(stamp, arrival)
            return None, False
        lim = self.limits
        if self._refused_since is None or arrival - self._last_refused > lim.resync_after:
            self._refused_since = arrival       # a new episode: the samples had stopped in between
            self._all_late = True
        self._last_refused = arrival
        self._all_late = self._all_late and reason == "late"
        wait = lim.late_resync_after if self._all_late else lim.resync_after
        if arrival - self._refused_since < wait:
            return reason, False
        self._lags.clear()
        self._accept(stamp, arrival)
        return reason, True

    def _problem(self, stamp, arrival, offset):
        lim = self.limits
        if self.last_stamp is not None and stamp <= self.last_stamp:
            return "out_of_order"
        if offset is not None and stamp - offset > arrival + lim.future_tolerance:
            return "future"
        lags = self._lags
        while len(lags) > 1 and lags[0][0] < arrival - lim.jump_window:
            lags.popleft()                  # expire, but never the last minimum: after a stall longer
                                            # than the window the released queue is still late
        if lags and arrival - stamp < lags[0][1] - lim.jump_tolerance:
            return "future"
        if lags and arrival - stamp > lags[0][1] + lim.late_tolerance:
            return "late"
        return None

    def _accept(self, stamp, arrival):
        lag = arrival - stamp
        lags = self._lags
        while lags and lags[-1][1] >= lag:
            lags.pop()                      # never the window's minimum again
        lags.append((arrival, lag))
        self.last_stamp = stamp
        self._refused_since = None
