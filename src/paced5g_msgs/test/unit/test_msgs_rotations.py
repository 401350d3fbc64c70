"""The one quaternion <-> ZYX Euler conversion (paced5g_msgs.rotations)."""
import math

import numpy as np
import pytest

from paced5g_msgs.rotations import euler_zyx_to_quaternion, quaternion_to_euler_zyx


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-1.0, 0.7, -2.5), (0.1, 1.4, 0.2)])
def test_round_trip(rpy):
    q = euler_zyx_to_quaternion(*rpy)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    assert np.allclose(quaternion_to_euler_zyx(*q), rpy, atol=1e-12)


def test_order_is_x_y_z_w_and_signs_follow_zyx():
    # 90 deg yaw: (0, 0, sin 45, cos 45)
    x, y, z, w = euler_zyx_to_quaternion(0.0, 0.0, math.pi / 2)
    assert np.allclose((x, y, z, w), (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    roll, pitch, yaw = quaternion_to_euler_zyx(math.sin(0.1), 0.0, 0.0, math.cos(0.1))
    assert np.allclose((roll, pitch, yaw), (0.2, 0.0, 0.0))


def test_pitch_is_clamped_at_the_pole():
    # slightly denormalised input past the pole gives +-pi/2, not a math domain error
    assert quaternion_to_euler_zyx(0.0, 0.7072, 0.0, 0.7072)[1] == pytest.approx(math.pi / 2)
