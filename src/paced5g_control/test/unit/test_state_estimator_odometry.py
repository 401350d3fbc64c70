import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from paced5g_control.odometry import odometry_from_msg, stamp_to_sec, state_vector
from paced5g_msgs.rotations import euler_zyx_to_quaternion, quaternion_to_euler_zyx


def fake_odometry(stamp=1.5, p=(0.1, 0.2, 0.8), v=(0.5, -0.3, 0.1), rpy=(0.1, -0.2, 0.3), cov0=0.0, q=None):
    """A duck-typed nav_msgs/Odometry."""
    qx, qy, qz, qw = q if q is not None else euler_zyx_to_quaternion(*rpy)
    return NS(header=NS(stamp=stamp),
              pose=NS(pose=NS(position=NS(x=p[0], y=p[1], z=p[2]), orientation=NS(x=qx, y=qy, z=qz, w=qw)),
                      covariance=[cov0] + [0.0] * 35),
              twist=NS(twist=NS(linear=NS(x=v[0], y=v[1], z=v[2]))))


@pytest.mark.parametrize("rpy", [(0, 0, 0), (0.1, -0.2, 0.3), (-0.5, 0.4, -2.5), (0.3, 1.2, 3.0)])
def test_euler_round_trip(rpy):
    np.testing.assert_allclose(quaternion_to_euler_zyx(*euler_zyx_to_quaternion(*rpy)), rpy, atol=1e-12)


def test_quaternion_matches_the_models_thrust_direction():
    # the model: thrust direction [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)] (yaw 0)
    phi, theta = 0.2, -0.3
    x, y, z, w = euler_zyx_to_quaternion(phi, theta, 0.0)
    col3 = [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)]  # R[:, 2]
    np.testing.assert_allclose(col3, [math.cos(phi) * math.sin(theta), -math.sin(phi),
                                      math.cos(phi) * math.cos(theta)], atol=1e-12)


def test_odometry_conversion():
    s, reason = odometry_from_msg(fake_odometry(stamp=NS(to_sec=lambda: 2.25)))
    assert reason is None and s.stamp == 2.25 and s.active
    np.testing.assert_allclose(state_vector(s), [0.1, 0.2, 0.8, 0.5, -0.3, 0.1, 0.1, -0.2], atol=1e-12)
    assert s.yaw == pytest.approx(0.3)


def test_invalid_odometry_is_refused_with_a_reason():
    assert odometry_from_msg(fake_odometry(p=(0, math.nan, 0))) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(v=(0, 0, math.inf))) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(stamp=math.nan)) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(q=(0, 0, 0, 0))) == (None, "bad_quaternion")
    assert odometry_from_msg(fake_odometry(q=(0, 0, 0, 1.2))) == (None, "bad_quaternion")
    s, _ = odometry_from_msg(fake_odometry(q=(0, 0, 0, 1.005)))  # near-unit: normalised
    assert s.roll == 0.0 and s.pitch == 0.0


def test_inactive_obstacle_flag():
    assert not odometry_from_msg(fake_odometry(cov0=-1.0))[0].active
    assert not odometry_from_msg(fake_odometry(cov0=math.nan))[0].active
    assert odometry_from_msg(fake_odometry(cov0=0.01))[0].active


def test_stamp_to_sec():
    assert stamp_to_sec(3) == 3.0 and stamp_to_sec(NS(to_sec=lambda: 1.25)) == 1.25
