import math

import pytest

from paced5g_msgs import crazyflie_cmd as cf


def test_hover_command_near_36300_for_27g():
    pwm = cf.thrust_to_pwm(0.027 * 9.81)
    assert 35800 < pwm < 36800


@pytest.mark.parametrize("f", [0.01, 0.1, 0.2649, 0.4, 0.55])
def test_thrust_map_inverse_round_trip(f):
    assert cf.pwm_to_thrust(cf.thrust_to_pwm(f)) == pytest.approx(f, rel=1e-9)


def test_thrust_map_is_monotonic_and_zero_at_zero():
    assert cf.pwm_to_thrust(0) == 0.0
    prev = 0.0
    for c in range(1000, 65536, 1000):
        f = cf.pwm_to_thrust(c)
        assert f > prev
        prev = f


def test_twist_conversion_units_signs_and_clamps():
    t = cf.command_to_twist_fields(0.3, math.radians(5.0), math.radians(-7.0), 0.0)
    assert t["linear_y"] == pytest.approx(5.0)
    assert t["linear_x"] == pytest.approx(-7.0)
    back = cf.twist_fields_to_command(t["linear_x"], t["linear_y"], t["linear_z"], t["angular_z"])
    assert back[0] == pytest.approx(0.3)
    big = cf.command_to_twist_fields(10.0, 1.0, -1.0)
    assert big["linear_z"] == cf.PWM_MAX_DRIVER
    assert big["linear_y"] == cf.ANGLE_MAX_DEG and big["linear_x"] == -cf.ANGLE_MAX_DEG
    assert cf.command_to_twist_fields(-1.0, 0, 0)["linear_z"] == 0.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_command_is_refused(bad):
    with pytest.raises(ValueError):
        cf.command_to_twist_fields(bad, 0.0, 0.0)
    with pytest.raises(ValueError):
        cf.command_to_twist_fields(0.3, bad, 0.0)


def test_nan_thrust_maps_to_motors_off():
    assert cf.motor_thrust_to_pwm(float("nan")) == 0.0


@pytest.mark.parametrize("yaw_rate, deg", [(1e9, -200.0), (-1e9, 200.0), (math.radians(90.0), -90.0),
                                           (math.radians(-201.0), 200.0)])
def test_yaw_rate_is_clamped_like_roll_and_pitch(yaw_rate, deg):
    """Issue #13 item 6: an authentic 1e9 rad/s went to the driver as 5.7e10 deg/s. (Signs: the
    firmware's legacy yaw rate is clockwise positive, issue #14.)"""
    t = cf.command_to_twist_fields(0.3, 0.0, 0.0, yaw_rate)
    assert t["angular_z"] == pytest.approx(deg) and abs(t["angular_z"]) <= cf.YAW_RATE_MAX_DEG


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_yaw_rate_is_refused(bad):
    with pytest.raises(ValueError):
        cf.command_to_twist_fields(0.3, 0.0, 0.0, bad)
