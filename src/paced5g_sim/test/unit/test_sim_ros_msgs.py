"""The interface conventions of the simulator's messages (docs/interfaces.md)."""
import io
import math

import pytest

pytest.importorskip("nav_msgs.msg")
pytest.importorskip("paced5g_msgs.msg")

import genpy  # noqa: E402

from paced5g_sim import ros_msgs  # noqa: E402
from paced5g_sim.link import Channel  # noqa: E402
from paced5g_sim.scenario import Scenario  # noqa: E402
from paced5g_sim.sim import CrazyflieSim, load_config  # noqa: E402


def test_odometry_frames_world_velocity_and_inactive_marker():
    cfg, _ = load_config()
    sim = CrazyflieSim(cfg, Scenario(start=(0.5, 1.0, 0.0), time_origin="start"))
    sim.step()
    samples = sim.sample_mocap()
    msg = ros_msgs.new_odometry("uav")
    ros_msgs.fill_odometry(msg, genpy.Time(12, 5), samples["uav"], 1e-8, 1e-6)
    assert (msg.header.frame_id, msg.child_frame_id, msg.header.stamp) == ("world", "uav", genpy.Time(12, 5))
    assert msg.pose.pose.position.x == pytest.approx(0.5, abs=0.003)
    assert msg.pose.pose.orientation.w == pytest.approx(1.0, abs=1e-4)   # level, yaw 0
    assert msg.pose.covariance[0] == 1e-8 and msg.pose.covariance[35] == 1e-6
    obs = ros_msgs.fill_odometry(ros_msgs.new_odometry("obstacle_0"), genpy.Time(1), samples["obstacle_0"], 1e-8, 0.0)
    assert samples["obstacle_0"][0] is False and obs.pose.covariance[0] == -1.0
    msg.serialize(io.BytesIO())           # the message is well formed


def test_ground_truth_and_link_stats_messages_serialise():
    cfg, _ = load_config()
    sim = CrazyflieSim(cfg)
    gt = ros_msgs.fill_ground_truth(ros_msgs.new_ground_truth(), genpy.Time(3), sim.ground_truth())
    assert gt.motors_locked and len(gt.motor_thrust) == 4 and gt.orientation.w == 1.0 and gt.position.y == 1.0
    ch = Channel({"delay": {"model": "constant", "value": 0.02}})
    ch.simulate([0.0, 0.01])
    ls = ros_msgs.link_stats_msg(genpy.Time(4), "up", "default", ch.stats.as_dict())
    assert (ls.delivered, ls.delay_mean, len(ls.histogram_edges)) == (2, pytest.approx(0.02), 151)
    empty = ros_msgs.link_stats_msg(genpy.Time(4), "down", "default", Channel({}).stats.as_dict())
    assert empty.delivered == 0 and math.isnan(empty.delay_mean)
    for m in (gt, ls, empty):
        m.serialize(io.BytesIO())
