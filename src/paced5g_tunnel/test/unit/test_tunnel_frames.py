"""Issue #14 at the onboard arbiter: odometry twist in the body frame (nav_msgs' child_frame_id) is
rotated to the world frame the failsafe flies on, and every tilt it sends is turned into the drone's
heading (the yaw of the latest local odometry)."""
import math

import pytest

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_body, tilt_to_body
from paced5g_tunnel.onboard import FAILSAFE, CommandArbiter

HOVER = 0.027 * 9.81
YAW = math.radians(90.0)
Q90 = euler_zyx_to_quaternion(0.0, 0.0, YAW)


def test_the_body_twist_reaches_the_failsafe_as_world_velocity():
    arb = CommandArbiter(10.0, {})
    body = rotate_to_body(*Q90, (0.5, 0.0, 0.0))           # flying +x world, facing +y: -x in the body
    assert body == pytest.approx((0.0, -0.5, 0.0), abs=1e-12)
    arb.on_odometry(0.0, (0.0, 0.0, 1.0), body, Q90)
    _, _, v = arb.failsafe._odom
    assert v == pytest.approx((0.5, 0.0, 0.0), abs=1e-12) and arb.yaw == pytest.approx(YAW)


def test_without_an_orientation_the_velocity_is_taken_as_world_frame():
    arb = CommandArbiter(10.0, {})
    arb.on_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))
    assert arb.failsafe._odom[2] == (0.5, 0.0, 0.0) and arb.yaw == 0.0


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.5), (math.nan, 0.0, 0.0, 1.0)])
def test_a_broken_quaternion_makes_the_odometry_unusable_not_a_wrong_velocity(q):
    arb = CommandArbiter(10.0, {"timeout": 0.25})
    arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    arb.on_odometry(0.3, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0), q)
    f = arb.tick(0.3)                                        # failsafe: no usable odometry -> blind
    assert arb.mode == FAILSAFE and arb.failsafe.phase == "blind" and all(math.isfinite(v) for v in f.values())
    assert arb.yaw == 0.0


def test_edge_and_failsafe_tilts_are_turned_into_the_heading():
    arb = CommandArbiter(10.0, {"timeout": 0.25})
    arb.on_odometry(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), Q90)
    f = arb.on_command(HOVER, 0.1, 0.0, 0.0, 0.0)            # world roll 0.1: toward -y
    r_b, p_b = tilt_to_body(0.1, 0.0, YAW)
    assert (f["linear_y"], f["linear_x"]) == pytest.approx((math.degrees(r_b), math.degrees(p_b)))
    assert f["linear_x"] == pytest.approx(-math.degrees(0.1)) and abs(f["linear_y"]) < 1e-9
    # the failsafe's brake against +x world motion: world pitch < 0, i.e. body roll < 0 at yaw 90
    arb.on_odometry(0.3, (0.0, 0.0, 1.0), rotate_to_body(*Q90, (0.5, 0.0, 0.0)), Q90)
    f = arb.tick(0.3)
    assert arb.mode == FAILSAFE and arb.failsafe.phase == "brake"
    _, phi_b, theta_b, _ = cf.twist_fields_to_command(**f)
    assert phi_b < -0.05 and abs(theta_b) < 1e-6   # body roll < 0 accelerates toward +y body = -x world
