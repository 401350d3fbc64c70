"""Issue #14 conventions in paced5g_msgs: the world-frame tilt rotated into a drone's heading, and
the Crazyflie's inverted legacy yaw rate (docs/interfaces.md "Conventions")."""
import math

import numpy as np
import pytest

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_world, tilt_to_body, tilt_to_world


def thrust_axis(roll, pitch, yaw):
    """R e3 of the ZYX angles, through the quaternion (independent of tilt_to_*)."""
    return np.array(rotate_to_world(*euler_zyx_to_quaternion(roll, pitch, yaw), (0.0, 0.0, 1.0)))


@pytest.mark.parametrize("roll, pitch, yaw", [(0.1, -0.2, 0.3), (-0.4, 0.35, 2.5), (0.0, 0.43, -1.2),
                                              (0.2, 0.0, math.pi)])
def test_the_body_tilt_has_the_world_tilts_thrust_axis(roll, pitch, yaw):
    r_b, p_b = tilt_to_body(roll, pitch, yaw)
    np.testing.assert_allclose(thrust_axis(r_b, p_b, yaw), thrust_axis(roll, pitch, 0.0), atol=1e-12)
    np.testing.assert_allclose(tilt_to_world(r_b, p_b, yaw), (roll, pitch), atol=1e-12)


def test_at_yaw_90_a_world_roll_becomes_a_negative_pitch():
    """World roll 0.1 accelerates toward -y; a drone facing +y (yaw 90 deg) gets there nose down."""
    r_b, p_b = tilt_to_body(0.1, 0.0, math.pi / 2)
    assert r_b == pytest.approx(0.0, abs=1e-12) and p_b == pytest.approx(-0.1, abs=1e-12)


def test_the_cmd_vel_tilt_is_rotated_by_the_drones_yaw():
    at0 = cf.command_to_twist_fields(0.3, 0.1, 0.05)
    assert (at0["linear_y"], at0["linear_x"]) == pytest.approx((math.degrees(0.1), math.degrees(0.05)))
    f = cf.command_to_twist_fields(0.3, 0.1, 0.05, 0.0, math.radians(90.0))
    r_b, p_b = tilt_to_body(0.1, 0.05, math.radians(90.0))
    assert (f["linear_y"], f["linear_x"]) == pytest.approx((math.degrees(r_b), math.degrees(p_b)))


@pytest.mark.parametrize("rate", [0.5, -0.5])
def test_a_counter_clockwise_yaw_rate_goes_out_negated_and_round_trips(rate):
    f = cf.command_to_twist_fields(0.3, 0.0, 0.0, rate)
    assert f["angular_z"] == pytest.approx(-math.degrees(rate))
    assert cf.twist_fields_to_command(**f)[3] == pytest.approx(rate)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_yaw_is_refused(bad):
    with pytest.raises(ValueError):
        cf.command_to_twist_fields(0.3, 0.1, 0.0, 0.0, bad)
