"""The report reads odometry velocity in both twist layouts (issue #14), from real rosbag files.

Since #14 the producers put nav_msgs/Odometry's twist in child_frame_id (the body frame); bags of
earlier missions held the world velocity there. The report tells them apart by run.yaml
(``odometry_twist``, written by the mission runner; a runner's run.yaml without it is an old run)
and always gives the world velocity; an unknown layout is refused with a warning (NaN, not a guess).
"""
import math
import os

import numpy as np
import pytest

rosbag = pytest.importorskip("rosbag")
rospy = pytest.importorskip("rospy")
nav_msgs = pytest.importorskip("nav_msgs.msg")
yaml = pytest.importorskip("yaml")

from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_body  # noqa: E402
from paced5g_sim.report.run import load_run  # noqa: E402
from paced5g_sim.topics import TWIST_BODY, TWIST_WORLD  # noqa: E402

T0 = 1.7e9
YAW = math.radians(120.0)


def world_velocity(k):
    return (0.5 * math.cos(0.1 * k), 0.5 * math.sin(0.1 * k), 0.05)


def write_run(path, layout, meta):
    """A run directory with an edge.bag of 50 yawed (120 deg), tilted UAV odometries; ``layout``
    decides what goes into the twist; ``meta`` (None: no run.yaml) is written as run.yaml."""
    os.makedirs(path)
    q = euler_zyx_to_quaternion(0.1, -0.15, YAW)
    with rosbag.Bag(os.path.join(path, "edge.bag"), "w") as bag:
        for k in range(50):
            m = nav_msgs.Odometry()
            m.header.stamp = rospy.Time.from_sec(T0 + 0.01 * k)
            m.header.frame_id, m.child_frame_id = "world", "uav"
            o = m.pose.pose.orientation
            o.x, o.y, o.z, o.w = q
            v = world_velocity(k)
            tw = rotate_to_body(*q, v) if layout == TWIST_BODY else v
            m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = tw
            bag.write("/uav/odometry", m, m.header.stamp)
    if meta is not None:
        with open(os.path.join(path, "run.yaml"), "w") as f:
            yaml.safe_dump(meta, f)


EXPECTED = np.array([world_velocity(k) for k in range(50)])
MISSION = {"name": "r", "edge_master": "http://127.0.0.1:11311", "onboard_master": "http://127.0.0.1:11312"}


@pytest.mark.parametrize("layout, meta", [
    (TWIST_BODY, dict(MISSION, odometry_twist=TWIST_BODY)),   # a mission since #14
    (TWIST_WORLD, MISSION),                                   # a mission before #14: no key
    (TWIST_WORLD, dict(MISSION, odometry_twist=TWIST_WORLD)),
    (TWIST_BODY, None),                                       # bags alone (a real flight): nav_msgs
], ids=["new mission", "old mission", "said world", "bags alone"])
def test_the_velocity_comes_out_world_frame(tmp_path, layout, meta):
    write_run(str(tmp_path / "run"), layout, meta)
    run = load_run(str(tmp_path / "run"))
    od = run.get("uav/odometry")
    np.testing.assert_allclose(od["v"], EXPECTED, atol=1e-9)
    assert run.odometry_twist == layout and not [w for w in run.warnings if "odometry_twist" in w]


def test_the_wrong_layout_would_have_misread_it(tmp_path):
    """The two layouts differ by far more than the tolerance above: the test can tell them apart."""
    write_run(str(tmp_path / "run"), TWIST_BODY, MISSION)            # new bags under an old-style run.yaml
    od = load_run(str(tmp_path / "run")).get("uav/odometry")
    assert np.max(np.linalg.norm(od["v"] - EXPECTED, axis=1)) > 0.5


def test_an_unknown_layout_is_refused_with_a_clear_warning(tmp_path):
    write_run(str(tmp_path / "run"), TWIST_BODY, dict(MISSION, odometry_twist="enu"))
    run = load_run(str(tmp_path / "run"))
    od = run.get("uav/odometry")
    assert np.all(np.isnan(od["v"])) and len(od["p"]) == 50
    assert any("odometry_twist = 'enu' is not one of" in w for w in run.warnings)
