"""The cmd_vel sign chain through driver, firmware and body: the same stack would fly a real Crazyflie."""
import math

import pytest

from paced5g_msgs import crazyflie_cmd as cc
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config

CFG, _ = load_config(mismatch="nominal")
HOVER = round(cc.thrust_to_pwm(CFG.physics.mass * CFG.physics.gravity))


def airborne(yaw=0.0, z=1.0):
    """A sim held at (0, 0, z) and released hovering: unlock with zero thrust, then hover PWM."""
    sim = CrazyflieSim(CFG, Scenario(start=(0.0, 0.0, z), yaw=yaw, held_until_thrust=True, time_origin="start"))
    sim.command(0.0, 0.0, 0.0, 0.0)
    for _ in range(5):
        sim.step()
    return sim


def fly(sim, seconds, linear_x=0.0, linear_y=0.0, thrust=HOVER, yaw_rate=0.0):
    """Send cmd_vel at 100 Hz for ``seconds``."""
    for k in range(int(round(seconds / CFG.dt))):
        if k % 5 == 0:
            sim.command(linear_x, linear_y, thrust, yaw_rate)
        sim.step()


def test_hover_pwm_holds_altitude():
    sim = airborne()
    fly(sim, 5.0)
    x, y, z = sim.quad.position
    assert abs(z - 1.0) < 0.01 and math.hypot(x, y) < 1e-3
    assert not sim.held and not sim.fw.motors_off


def test_positive_pitch_accelerates_toward_plus_x():
    sim = airborne()
    fly(sim, 0.6, linear_x=5.0)
    vx, vy, _ = sim.quad.velocity
    assert vx > 0.2 and abs(vy) < 0.01 * vx
    assert sim.quad.euler()[1] == pytest.approx(math.radians(5.0), rel=0.1)


def test_positive_roll_accelerates_toward_minus_y():
    sim = airborne()
    fly(sim, 0.6, linear_y=5.0)
    vx, vy, _ = sim.quad.velocity
    assert vy < -0.2 and abs(vx) < 0.01 * abs(vy)
    assert sim.quad.euler()[0] == pytest.approx(math.radians(5.0), rel=0.1)


def test_at_yaw_90_the_body_frame_rotates_with_the_heading():
    sim = airborne(yaw=math.pi / 2)
    fly(sim, 0.6, linear_x=5.0)       # nose (body x) points to +y world
    vx, vy, _ = sim.quad.velocity
    assert vy > 0.2 and abs(vx) < 0.02 * vy


def test_positive_cmd_vel_yaw_rate_turns_clockwise_as_the_firmware_does():
    """The legacy RPYT yaw rate is inverted in the firmware (docs/sources.md#crazyflie-yaw): a
    positive angular.z turns the drone clockwise seen from above (yaw decreasing, ENU)."""
    sim = airborne()
    fly(sim, 1.0, yaw_rate=30.0)
    assert -math.radians(30.0) < sim.quad.euler()[2] < -0.1


def test_more_thrust_climbs_less_falls():
    up, down = airborne(), airborne()
    fly(up, 0.5, thrust=HOVER + 3000)
    fly(down, 0.5, thrust=HOVER - 3000)
    assert up.quad.position[2] > 1.05 and down.quad.position[2] < 0.95


def test_the_onboard_tunnels_conversion_round_trips_through_the_sim():
    """u = (F, phi_d, theta_d) -> cmd_vel (crazyflie_cmd) -> sim: the body settles at phi_d, theta_d."""
    sim = airborne()
    f = cc.command_to_twist_fields(CFG.physics.mass * CFG.physics.gravity / math.cos(0.1), 0.1, -0.05)
    fly(sim, 1.5, linear_x=f["linear_x"], linear_y=f["linear_y"], thrust=f["linear_z"])
    roll, pitch, _ = sim.quad.euler()
    assert roll == pytest.approx(0.1, abs=0.005) and pitch == pytest.approx(-0.05, abs=0.005)
