"""mocap_odometry: bridge pose streams (generated here) with noise, stamp jitter, occlusions,
frozen and broken poses, outliers and bad stamps, to the odometry the tunnel sends up."""
import math
import random

import pytest

from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_world
from paced5g_sim.mocap import MarkerTrack, MocapParams
from paced5g_sim.mocap_odometry import MocapOdometry, MocapOdometryParams

T = 0.01            # the bridge's nominal period [s]
NOISE = 0.0003      # the sim's (and a Vicon's) position noise [m]
JITTER = 0.0005     # stamp error std [s]
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def circle(t):
    """The mission's fast circle: 1 m at 0.5 m/s, 1 m up; (position, world velocity)."""
    w = 0.5
    return (math.cos(w * t), 1.0 + math.sin(w * t), 1.0), (-w * math.sin(w * t), w * math.cos(w * t), 0.0)


def dodge(t):
    """Straight at 0.5 m/s along y, with a dodge along x at t = 2 s: +3 m/s^2 for 0.3 s, -3 for 0.3 s."""
    if t < 2.0:
        vx, px = 0.0, 0.0
    elif t < 2.3:
        d = t - 2.0
        vx, px = 3.0 * d, 1.5 * d * d
    elif t < 2.6:
        d = t - 2.3
        vx, px = 0.9 - 3.0 * d, 0.135 + 0.9 * d - 1.5 * d * d
    else:
        vx, px = 0.0, 0.27
    return (px, 1.0 + 0.5 * t, 1.0), (vx, 0.5, 0.0)


def stream(traj, seconds, seed=1, occlusions=(), jitter=JITTER, attitude=IDENTITY):
    """(true time, stamp, arrival, measured position, quaternion, true velocity) at 100 Hz, none
    inside an occlusion (as vicon_bridge: nothing published for an occluded segment)."""
    rng = random.Random(seed)
    for k in range(int(round(seconds / T))):
        t = k * T
        if any(a <= t < a + d for a, d in occlusions):
            continue
        p, v = traj(t)
        z = tuple(c + rng.gauss(0.0, NOISE) for c in p)
        stamp = t + max(-3 * jitter, min(3 * jitter, rng.gauss(0.0, jitter))) if jitter else t
        yield t, stamp, t + 0.002, z, attitude, v


def fly(core, samples):
    """Feed ``samples``; returns [(true time, published OdometryOut, true velocity)]."""
    out = []
    for t, stamp, arrival, z, q, v in samples:
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    return out


def world_velocity(o):
    return rotate_to_world(*o.orientation, o.velocity)


def err(o, v):
    return math.sqrt(sum((a - b) ** 2 for a, b in zip(world_velocity(o), v)))


def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / len(xs))


def uav(**kw):
    return MocapOdometry(MocapOdometryParams(**kw))


def ball(**kw):
    kw = dict(dict(body="ball", acceleration_noise=0.2, init_velocity_sigma=10.0), **kw)
    return MocapOdometry(MocapOdometryParams(**kw))


def finite_difference_errors(traj, seconds, jitter, seed=1):
    """The simulator's odometry velocity (finite difference at the nominal rate, low-passed) on
    the same kind of stream: the baseline the filter must beat."""
    track = MarkerTrack(MocapParams(position_noise=NOISE), random.Random(seed))
    errs = []
    for t, stamp, _, _, _, v in stream(traj, seconds, seed, jitter=jitter):
        p, _ = traj(stamp)      # sampled off the nominal grid by the stamp's error: the difference sees it
        _, _, vel = track.sample(p)
        errs.append((t, math.sqrt(sum((a - b) ** 2 for a, b in zip(vel, v)))))
    return errs


# --- velocity quality -------------------------------------------------------------------------------
def test_circle_velocity_error_beats_the_finite_difference():
    out = fly(uav(), stream(circle, 20.0))
    kf = rms([err(o, v) for t, o, v in out if t > 1.0])
    fd = rms([e for t, e in finite_difference_errors(circle, 20.0, JITTER) if t > 1.0])
    assert kf < 0.035, kf               # 3D RMS [m/s] on the fast circle, noise 0.3 mm, jitter 0.5 ms
    assert kf < 0.75 * fd, (kf, fd)     # and clearly better than the simulator's old estimate


def test_dodge_lag_no_worse_than_the_finite_difference():
    """A 3 m/s^2 step of acceleration (worse than any the attitude loop makes): the filter's peak
    error stays at the finite difference's, whose lag is only 13 ms."""
    out = fly(uav(), stream(dodge, 4.0))
    peak = max(err(o, v) for t, o, v in out if 1.9 < t < 3.0)
    fd_peak = max(e for t, e in finite_difference_errors(dodge, 4.0, JITTER) if 1.9 < t < 3.0)
    assert peak < 0.12, peak
    assert peak < 1.3 * fd_peak, (peak, fd_peak)


def test_body_frame_twist_at_a_yawed_tilted_attitude():
    """Twist in child_frame_id: rotated to the body by the measured attitude; back to the world
    it is the world velocity; the published covariance is the world one rotated alike."""
    q = euler_zyx_to_quaternion(0.1, -0.2, math.radians(90.0))
    out = fly(uav(), stream(circle, 5.0, attitude=q))
    t, o, v = out[-1]
    assert err(o, v) < 0.06
    assert o.orientation == pytest.approx(q)
    body = o.velocity
    assert abs(body[0] - v[0]) > 0.1 or abs(body[1] - v[1]) > 0.1   # yaw 90 deg: the axes differ
    cov = o.velocity_cov
    assert cov[1] == pytest.approx(cov[3]) and cov[2] == pytest.approx(cov[6])   # symmetric
    level = fly(uav(), stream(circle, 5.0))[-1][1].velocity_cov
    assert sum(cov[0::4]) == pytest.approx(sum(level[0::4]), rel=1e-6)          # a rotation keeps the trace
    assert cov[1] != pytest.approx(0.0, abs=1e-12) or cov[2] != pytest.approx(0.0, abs=1e-12)


# --- occlusions, gaps, re-initialisation ------------------------------------------------------------
def test_two_100ms_occlusions_no_velocity_spike():
    """A naive difference over an occlusion divides 110 ms of motion by 10 ms: 11x the speed. The
    filter predicts across it; its error after the gap stays within the steady-state band."""
    occ = [(5.0, 0.1), (9.0, 0.1)]
    core = uav()
    out = fly(core, stream(circle, 12.0, occlusions=occ))
    steady = max(err(o, v) for t, o, v in out if 1.0 < t < 4.9)
    after = [err(o, v) for t, o, v in out if any(a + d <= t < a + d + 0.3 for a, d in occ)]
    assert len(after) == 2 * 30
    assert max(after) < 0.08, max(after)           # [m/s], the speed is 0.5 m/s
    assert max(after) < 1.5 * steady + 0.01, (max(after), steady)
    assert core.counts["reinit_gap"] == 0          # 100 ms < max_gap: bridged, not restarted
    gaps = [b[0] - a[0] for a, b in zip(out, out[1:])]
    assert max(gaps) == pytest.approx(0.11, abs=1e-6)   # nothing published during an occlusion


def test_long_gap_reinitialises_and_velocity_is_unknown_until_known():
    core = uav()
    out = fly(core, stream(circle, 6.0, occlusions=[(3.0, 0.5)]))
    assert core.counts["reinit_gap"] == 1
    first_after = min(t for t, _, _ in out if t >= 3.5)
    # not published until the velocity's std is below max_velocity_sigma: a few samples
    assert 3.505 < first_after < 3.55, first_after
    # the start is unknown too, for as many samples
    assert core.counts["velocity_unknown"] == round((first_after - 3.5) / T) + round(out[0][0] / T)
    assert max(err(o, v) for t, o, v in out if t >= 3.5) < 0.25
    assert max(err(o, v) for t, o, v in out if t >= 3.8) < 0.08


def test_frozen_pose_is_not_a_measurement():
    """A bridge that repeats its last frame while the body is lost (new stamps, same pose): each
    repeat is dropped, and the filter does not see a stop (which would be a velocity spike)."""
    core = uav()
    out = []
    frozen = None
    for t, stamp, arrival, z, q, v in stream(circle, 6.0):
        if 3.0 <= t < 3.1:
            frozen = frozen or z
            z = frozen
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    assert core.counts["frozen"] == 9      # the first of the ten is the genuine pose
    assert max(err(o, v) for t, o, v in out if t > 1.0) < 0.08


@pytest.mark.parametrize("bad", [(float("nan"), 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5)])
def test_broken_quaternions_and_nans_are_dropped_without_a_spike(bad):
    core = uav()
    out = []
    for t, stamp, arrival, z, q, v in stream(circle, 4.0):
        if 2.0 <= t < 2.1:
            q = bad
        if 2.5 <= t < 2.55:
            z = (z[0], float("inf"), z[2])
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    dropped = core.counts["bad_quaternion"] + core.counts["non_finite"]
    assert dropped == 15
    assert max(err(o, v) for t, o, v in out if t > 1.0) < 0.08
    assert all(math.isfinite(c) for _, o, _ in out for c in o.position + o.velocity)


def test_garbage_types_are_counted():
    core = uav()
    assert core.on_pose("x", 0.0, (0, 0, 0), IDENTITY) is None
    assert core.on_pose(0.0, 0.0, (0, 0), IDENTITY) is None
    assert core.on_pose(0.0, 0.0, None, IDENTITY) is None
    assert core.counts["non_finite"] == 3


# --- outliers ----------------------------------------------------------------------------------------
def test_single_outliers_are_gated():
    """A marker swap moves one frame by 5 cm: gated, counted, no effect on the velocity."""
    core = uav()
    out = []
    for k, (t, stamp, arrival, z, q, v) in enumerate(stream(circle, 8.0)):
        if k % 100 == 50 and t > 1.0:
            z = (z[0] + 0.05, z[1], z[2])
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    assert core.counts["outlier"] == 7
    assert core.counts["reinit_outliers"] == 0
    assert max(err(o, v) for t, o, v in out if t > 1.0) < 0.08


def test_a_real_jump_reinitialises_after_max_outliers():
    """The body really is 20 cm elsewhere (a recalibration): after max_outliers gated poses the
    filter restarts there instead of refusing it for ever."""
    core = uav()
    out = []
    for t, stamp, arrival, z, q, v in stream(circle, 5.0):
        if t >= 3.0:
            z = (z[0] + 0.2, z[1], z[2])
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    assert core.counts["outlier"] == 5 and core.counts["reinit_outliers"] == 1
    t, o, _ = out[-1]
    assert o.position[0] == pytest.approx(circle(t)[0][0] + 0.2, abs=0.002)
    assert max(err(o, v) for t, o, v in out if t > 3.3) < 0.08


# --- stamps ----------------------------------------------------------------------------------------
def test_duplicate_out_of_order_and_future_stamps_are_counted_drops():
    core = uav()
    samples = list(stream(circle, 3.0))
    out = []
    for i, (t, stamp, arrival, z, q, v) in enumerate(samples):
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
        if i == 150:
            assert core.on_pose(stamp, arrival, z, q) is None                      # duplicate
            assert core.on_pose(stamp - 0.05, arrival, samples[145][3], q) is None  # out of order
            assert core.on_pose(arrival + 0.2, arrival, z, q) is None               # future
    c = core.counts
    assert (c["duplicate"], c["out_of_order"], c["future"]) == (1, 1, 1)
    assert max(err(o, v) for t, o, v in out if t > 1.0) < 0.08
    stamps = [o.stamp for _, o, _ in out]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_clock_step_back_resyncs_after_max_gap():
    """The source clock steps back 10 s: every stamp is 'out of order' until max_gap of arrival
    time has passed, then the newest is the new baseline and odometry flows again."""
    core = uav()
    out = []
    for t, stamp, arrival, z, q, v in stream(circle, 4.0):
        if t >= 2.0:
            stamp -= 10.0
        o = core.on_pose(stamp, arrival, z, q)
        if o is not None:
            out.append((t, o, v))
    assert core.counts["resync"] == 1
    assert core.counts["out_of_order"] == 26   # 2.00 ... 2.25 s
    assert max(t for t, _, _ in out) == pytest.approx(3.99)
    assert out[-1][1].stamp == pytest.approx(3.99 - 10.0, abs=0.002)


# --- the ball ----------------------------------------------------------------------------------------
def throw(t0, p0, v0, g=9.81):
    def traj(t):
        d = max(0.0, t - t0)
        return ((p0[0] + v0[0] * d, p0[1] + v0[1] * d, p0[2] + v0[2] * d - 0.5 * g * d * d),
                (v0[0], v0[1], v0[2] - g * d))
    return traj


def test_ball_velocity_with_gravity_as_input():
    traj = throw(0.0, (1.2, -2.6, 1.0), (-1.5, 4.5, 3.0))
    core = ball()
    out = fly(core, stream(traj, 0.9))
    assert out[0][1].child == "obstacle_0" and out[0][1].orientation == IDENTITY
    assert out[0][0] <= 0.05          # published from the few first samples on
    late = [err(o, v) for t, o, v in out if t > 0.15]
    assert rms(late) < 0.05, rms(late)   # [m/s] at ~5 m/s (a 0.5 ms stamp error is 2.5 mm there)
    # a constant-velocity filter without the gravity input lags g * its time constant
    cv = fly(ball(gravity=0.0), stream(traj, 0.9))
    assert rms([err(o, v) for t, o, v in cv if t > 0.15]) > 2.0 * rms(late)


def test_ball_inactive_after_timeout_at_its_last_position_then_back():
    traj = throw(0.0, (0.0, 0.0, 1.0), (0.0, 2.0, 2.0))
    core = ball(index=1)
    assert core.poll(0.0).active is False                     # never seen: inactive
    assert core.poll(0.01) is None                            # at inactive_rate only
    last = None
    for _, stamp, arrival, z, q, _ in stream(traj, 0.5):
        o = core.on_pose(stamp, arrival, z, q)
        last = o or last
        assert core.poll(arrival) is None                     # seen: no inactive message
    t_last = 0.49 + 0.002
    assert core.poll(t_last + 0.29) is None                   # within ball_timeout
    dead = core.poll(t_last + 0.31)
    assert dead.active is False and dead.child == "obstacle_1"
    assert dead.position == pytest.approx(last.position, abs=1e-9)
    assert dead.stamp > last.stamp
    assert core.counts["timeouts"] == 1
    assert core.poll(t_last + 0.32) is None and core.poll(t_last + 0.37).active is False   # 20 Hz
    # seen again: a new track (velocity unknown first), active again
    outs = [core.on_pose(s, s + 0.002, z, q) for _, s, _, z, q, _ in stream(throw(1.0, (0, 0, 1), (0, 2, 2)), 1.2)
            if s >= 1.0]
    assert outs[0] is None and any(o is not None and o.active for o in outs)
    assert core.counts["timeouts"] == 1


def test_uav_never_published_inactive():
    core = uav()
    fly(core, stream(circle, 1.0))
    assert core.poll(100.0) is None
    assert core.stale(100.0) and not core.stale(0.99 + 0.002 + 0.1)
    assert core.status(100.0)[0] is False and core.status(0.99)[0] is True
    assert ball().status(100.0) == (True, "inactive")


def test_params_are_checked():
    with pytest.raises(ValueError):
        MocapOdometryParams.from_dict({"body": "car"})
    with pytest.raises(ValueError):
        MocapOdometryParams.from_dict({"ball_timeout": 0.1, "max_gap": 0.2})
    with pytest.raises(ValueError):
        MocapOdometryParams.from_dict({"unknown": 1})
    p = MocapOdometryParams.from_dict({"body": "ball", "index": 2, "input_type": "pose"})
    assert (p.child, p.topic, p.output_topic) == ("obstacle_2", "mocap/obstacle_2/pose", "obstacle/odometry")


# --- what the failsafe sees ---------------------------------------------------------------------------
def test_failsafe_sees_an_occlusion_as_stale_odometry():
    """The onboard failsafe, in charge (holding), fed the node's output at its arrival times: a
    100 ms occlusion is bridged (it keeps holding on fresh odometry), a 0.5 s one is silence, and
    it flies blind ``odom_timeout`` after the last odometry instead of on a guessed velocity."""
    from paced5g_tunnel.failsafe import BLIND, HOLD, FailsafeParams, LinkLossFailsafe

    def hover(t):
        return (0.0, 1.0, 1.0), (0.0, 0.0, 0.0)

    fs = LinkLossFailsafe(FailsafeParams(brake_speed=1.0))
    core = uav()
    poses = {round(t / T): (stamp, arrival, z, q) for t, stamp, arrival, z, q, _ in
             stream(hover, 5.0, occlusions=[(2.0, 0.1), (3.0, 0.5)])}
    phases = []
    for k in range(500):            # the failsafe's clock runs on, poses or not
        t = k * T
        if k in poses:
            stamp, arrival, z, q = poses[k]
            o = core.on_pose(stamp, arrival, z, q)
            if o is not None:
                fs.update_odometry(arrival, o.position, world_velocity(o))
        if k == 100:
            fs.engage(t + 0.002)
        if k >= 100:
            fs.command(t + 0.002)
            phases.append((t, fs.phase))
    before = [p for t, p in phases if t < 2.99]
    assert set(before) == {HOLD}                  # the 100 ms occlusion did not starve it
    blind_at = min(t for t, p in phases if p == BLIND)
    assert 3.19 <= blind_at <= 3.22, blind_at      # 0.2 s after the last pose before the long occlusion
