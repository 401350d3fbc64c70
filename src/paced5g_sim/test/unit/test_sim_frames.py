"""Issue #14 on the simulator: the yaw-rate sign chain from ControlStamped to the sim's yaw motion,
the odometry twist in child_frame_id from the producer back to the estimator's world velocity, and
the onboard failsafe braking a drone that faces another way than the MPC's model assumes."""
import math

import numpy as np
import pytest

from paced5g_control.odometry import odometry_from_msg
from paced5g_msgs import crazyflie_cmd as cc
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config
from paced5g_tunnel.failsafe import BRAKE, HOLD
from paced5g_tunnel.onboard import FAILSAFE, CommandArbiter

msg = pytest.importorskip("paced5g_msgs.msg")
ros_msgs = pytest.importorskip("paced5g_sim.ros_msgs")
rosio = pytest.importorskip("paced5g_tunnel.rosio")

CFG, _ = load_config(mismatch="realistic")
HOVER_N = CFG.physics.mass * CFG.physics.gravity


def airborne(yaw=0.0, velocity=(0.0, 0.0, 0.0)):
    """A sim released hovering at (0, 0, 1) with heading ``yaw`` (and a velocity), thrust unlocked."""
    sim = CrazyflieSim(CFG, Scenario(start=(0.0, 0.0, 1.0), yaw=yaw, held_until_thrust=True, time_origin="start"))
    sim.command(0.0, 0.0, 0.0, 0.0)
    sim.step()
    hover = cc.command_to_twist_fields(HOVER_N, 0.0, 0.0)
    sim.command(hover["linear_x"], hover["linear_y"], hover["linear_z"], hover["angular_z"])
    for _ in range(5):
        sim.step()
    assert not sim.held
    sim.quad.s[3:6] = list(velocity)
    return sim


def odometry_of(sim, stamp):
    """The uav/odometry the sim node publishes now (ros_msgs, the producer), as a message."""
    m = ros_msgs.new_odometry("uav")
    return ros_msgs.fill_odometry(m, stamp, sim.sample_mocap()["uav"], 1e-6, 1e-6)


def test_a_positive_controlstamped_yaw_rate_turns_the_sim_counter_clockwise():
    """ControlStamped.yaw_rate (ENU) -> onboard arbiter (crazyflie_cmd) -> geometry_msgs/Twist
    cmd_vel -> driver -> firmware (inverted legacy rate) -> body: yaw grows at about the rate."""
    sim, arb = airborne(), CommandArbiter(10.0, {})
    c = msg.ControlStamped(thrust=HOVER_N, roll=0.0, pitch=0.0, yaw_rate=math.radians(30.0), health=0)
    for k in range(int(2.0 / CFG.dt)):
        if k % 10 == 0:                                  # 50 Hz
            tw = rosio.twist(arb.on_command(c.thrust, c.roll, c.pitch, c.yaw_rate, k * CFG.dt, health=c.health))
            assert tw.angular.z == pytest.approx(-30.0)   # the firmware's clockwise-positive legacy rate
            sim.command(tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.z)
        sim.step()
    yaw = sim.quad.euler()[2]
    assert math.radians(45.0) < yaw < math.radians(62.0)  # 60 deg in 2 s less the firmware's lag


@pytest.mark.parametrize("yaw", [0.0, math.radians(90.0), math.radians(-135.0)])
def test_the_producers_body_twist_reads_back_as_the_world_velocity(yaw):
    sim = airborne(yaw, velocity=(0.4, -0.3, 0.1))
    m = None
    for k in range(25):                       # a few mocap samples: the bridge's velocity estimate is running
        if sim.mocap_due():
            m = odometry_of(sim, k * CFG.dt)
        sim.step()
    v_world = sim.mocap.tracks["uav"]._vel
    assert m.child_frame_id == "uav" and math.hypot(*v_world[:2]) > 0.4
    q = m.pose.pose.orientation
    w, x, y, z = q.w, q.x, q.y, q.z           # R(q), written out: body -> world
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    tw = m.twist.twist.linear
    np.testing.assert_allclose(R @ [tw.x, tw.y, tw.z], v_world, atol=1e-9)   # twist in child_frame_id
    c, s = math.cos(yaw), math.sin(yaw)       # nearly level: the world velocity turned by -yaw
    assert (tw.x, tw.y) == pytest.approx((c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]),
                                         abs=0.01)
    sample, why = odometry_from_msg(m)
    assert why is None
    np.testing.assert_allclose(sample.velocity, v_world, atol=1e-9)
    assert sample.yaw == pytest.approx(yaw, abs=0.01)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -150.0])
def test_the_failsafe_brakes_and_holds_at_any_heading(yaw_deg):
    """Link lost at 0.5 m/s along +x: the failsafe's world-frame brake tilts, rotated into the
    drone's heading, stop it along its velocity (no sideways swerve) and hold near the stop."""
    sim = airborne(math.radians(yaw_deg), velocity=(0.5, 0.0, 0.0))
    arb = CommandArbiter(10.0, {})
    arb.on_command(HOVER_N, 0.0, 0.0, 0.0, 0.0)          # one edge command, then silence
    max_side, t = 0.0, 0.0
    phases = set()
    for k in range(int(4.0 / CFG.dt)):
        t = k * CFG.dt
        if sim.mocap_due():
            m = odometry_of(sim, t)
            p, v, q = m.pose.pose.position, m.twist.twist.linear, m.pose.pose.orientation
            arb.on_odometry(t, (p.x, p.y, p.z), (v.x, v.y, v.z), (q.x, q.y, q.z, q.w))
        f = arb.tick(t) if k % 10 == 0 else None
        if f is not None:
            sim.command(f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"])
        if arb.mode == FAILSAFE:
            phases.add(arb.failsafe.phase)
        sim.step()
        max_side = max(max_side, abs(sim.quad.position[1]))
    x, y, z = sim.quad.position
    assert {BRAKE, HOLD} <= phases
    assert math.hypot(*sim.quad.velocity[:2]) < 0.05
    assert max_side < 0.03 and 0.05 < x < 0.4 and abs(z - 1.0) < 0.1
    assert abs(arb.yaw - math.radians(yaw_deg)) < 0.05
