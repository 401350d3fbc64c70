"""The mocap path under review (REV, session 6): a bridge holding its last frame, and the two
pieces fitted together - mocap_to_odometry's output, as the nav_msgs/Odometry it publishes, read
by the edge's estimator (odometry_from_msg, obstacle_id, the obstacle tracker) as the node does."""
import math
import random

import pytest

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.obstacle_tracker import obstacle_id
from paced5g_control.odometry import odometry_from_msg
from paced5g_control.params import ModelParams
from paced5g_msgs.rotations import euler_zyx_to_quaternion
from paced5g_sim.mocap_odometry import MocapOdometry, MocapOdometryParams

pytest.importorskip("nav_msgs.msg")
from paced5g_sim import mocap_ros  # noqa: E402  (needs the message modules)

G = 9.81


def _ball_core(index=0):
    return MocapOdometry(MocapOdometryParams(body="ball", index=index, acceleration_noise=0.2,
                                             init_velocity_sigma=10.0))


def test_a_bridge_holding_its_last_frame_stamp_and_all_makes_the_ball_inactive():
    """docs/sources.md: some bridges repeat the last pose while the body is lost. With its stamp
    repeated too, every repeat was a 'duplicate' stamp refusal, so every max_gap a 'resync'
    re-initialised on it and the ball counted as seen: never published inactive."""
    core = _ball_core()
    for k in range(50):
        t = k * 0.01
        core.on_pose(t, t + 0.002, (1.0 + 3 * t, 0.0, 1.0 + 2 * t - 0.5 * G * t * t), (0, 0, 0, 1))
    held = (0.49, (1.0 + 3 * 0.49, 0.0, 1.0 + 2 * 0.49 - 0.5 * G * 0.49 ** 2))
    inactive = []
    for k in range(50, 150):
        now = k * 0.01 + 0.002
        assert core.on_pose(held[0], now, held[1], (0, 0, 0, 1)) is None
        o = core.poll(now)
        if o is not None and not o.active:
            inactive.append(now)
    assert core.counts["resync"] == 0 and core.counts["duplicate"] == 100
    assert inactive and inactive[0] - 0.492 == pytest.approx(0.3, abs=0.011)   # ball_timeout


def _edge(stamp_noise):
    return StateEstimatorCore(ModelParams(), {"delay": {"prior": 0.1}, "obstacles": {"stamp_noise": stamp_noise}})


def _to_edge(edge, msg, out, now):
    """What nodes/state_estimator does with one obstacle/odometry message."""
    m = mocap_ros.fill_odometry(msg, out)
    sample, reason = odometry_from_msg(m)
    return edge.on_obstacle_odometry(sample, now, reason, obstacle_id(m.child_frame_id))


def test_thrown_balls_through_mocap_to_odometry_into_the_edge_tracker():
    """Throws seen by a bridge (0.3 mm noise, 0.5 ms stamp jitter, a 100 ms occlusion in flight),
    through mocap_to_odometry (ball 2) into the edge: the id survives, the occlusion does not end
    the track, every active prediction is within 5 cm of the truth at its instant (issue #17),
    and when the ball is lost the node's inactive marking ends the track."""
    rng = random.Random(4)
    worst, ended = 0.0, []
    for throw in range(20):
        core, edge = _ball_core(index=2), _edge(0.0005)
        msg = mocap_ros.new_odometry(core.p.child)
        p0 = (rng.uniform(-3, -2), rng.uniform(-1, 1), rng.uniform(0.8, 1.5))
        v0 = (rng.uniform(3, 8), rng.uniform(-1, 1), rng.uniform(1, 3))
        occluded = rng.uniform(0.1, 0.25)

        def truth(f, p0=p0, v0=v0):
            return (p0[0] + v0[0] * f, p0[1] + v0[1] * f, p0[2] + v0[2] * f - 0.5 * G * f * f)

        active_seen = ids = 0
        for k in range(100):
            f = k * 0.01
            now = f + 0.004
            seen = f < 0.45 and not occluded <= f < occluded + 0.1     # lost (caught) at 0.45 s
            if seen:
                z = [c + rng.gauss(0.0, 0.0003) for c in truth(f)]
                out = core.on_pose(f + max(-0.0015, min(0.0015, rng.gauss(0.0, 0.0005))), now, z, (0, 0, 0, 1))
                if out is not None:
                    _to_edge(edge, msg, out, now)
            out = core.poll(now)
            if out is not None:
                _to_edge(edge, msg, out, now)
            for o in edge.predict_obstacles(now):
                ids |= 1 << o.id
                if o.track == "ended":
                    ended.append((throw, f))
                elif o.state.active:
                    active_seen += 1
                    worst = max(worst, math.dist(o.state.x[:3], truth(o.state.measurement_stamp + o.state.tau)))
            if occluded <= f < occluded + 0.1:
                assert edge.tracker.live() == 1                  # coasting through the occlusion
        assert ids == 1 << 2 and active_seen > 10
        assert edge.status()["obstacle_track_ended_inactive"] == 1
    assert worst < 0.05, worst
    # ended by the node's inactive marking, ball_timeout (0.3 s) after the last pose, not by the
    # edge's own obstacle_max_age (0.5 s)
    assert all(0.74 <= f <= 0.77 for _, f in ended) and len(ended) == 20, ended


def test_uav_twist_in_the_body_frame_reads_back_as_the_world_velocity_at_the_edge():
    """mocap_to_odometry's body-frame twist, as a message, through the edge's odometry_from_msg."""
    core = MocapOdometry(MocapOdometryParams())
    quat = euler_zyx_to_quaternion(0.2, -0.15, 1.1)        # roll, pitch, yaw -> (x, y, z, w)
    v = (0.8, -0.4, 0.3)
    msg = mocap_ros.new_odometry("uav")
    sample = None
    for k in range(60):
        t = k * 0.01
        out = core.on_pose(t, t + 0.002, tuple(1.0 + c * t for c in v), quat)
        if out is not None:
            sample, reason = odometry_from_msg(mocap_ros.fill_odometry(msg, out))
            assert reason is None
    assert msg.child_frame_id == "uav"
    assert list(sample.velocity) == pytest.approx(v, abs=0.01)
    assert (sample.roll, sample.pitch, sample.yaw) == pytest.approx((0.2, -0.15, 1.1), abs=1e-6)
