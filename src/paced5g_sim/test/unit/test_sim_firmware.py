"""Thrust lock, setpoint watchdog and the handling of bad cmd_vel (never a NaN in the physics)."""
import math
import random

import pytest

from paced5g_msgs import crazyflie_cmd as cc
from paced5g_sim.driver import COUNTERS, cmd_vel_to_setpoint, new_counts
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config

CFG, _ = load_config()
HOVER = round(cc.thrust_to_pwm(CFG.physics.mass * CFG.physics.gravity))
LIFT = HOVER + 4000


def on_floor():
    return CrazyflieSim(CFG, Scenario(start=(0.0, 1.0, 0.0)))


def steps(sim, seconds, cmd=None, every=5):
    for k in range(int(round(seconds / CFG.dt))):
        if cmd is not None and k % every == 0:
            sim.command(*cmd)
        sim.step()


def test_thrust_is_locked_until_a_zero_thrust_command():
    sim = on_floor()
    steps(sim, 1.0, (0.0, 0.0, LIFT, 0.0))
    assert sim.quad.position[2] == 0.0 and sim.fw.motors_off
    assert sim.fw.counts["locked_setpoints"] == 100
    sim.command(0.0, 0.0, 0.0, 0.0)          # what crazyflie_ros sends first, and the onboard tunnel too
    steps(sim, 1.0, (0.0, 0.0, LIFT, 0.0))
    assert sim.quad.position[2] > 0.2 and not sim.fw.motors_off


def test_thrust_below_1000_stops_the_motors():
    sim = on_floor()
    sim.command(0.0, 0.0, 0.0, 0.0)
    steps(sim, 0.2, (0.0, 0.0, 999.0, 0.0))
    assert sim.fw.motors_off and max(sim.quad.motor_thrusts()) == 0.0


def test_the_scenario_clock_starts_at_the_first_thrust():
    sim = on_floor()
    steps(sim, 0.5, (0.0, 0.0, 0.0, 0.0))
    assert sim.scenario_time is None
    steps(sim, 0.3, (0.0, 0.0, LIFT, 0.0))
    assert sim.scenario_time == pytest.approx(0.3, abs=0.005)


def hovering_sim():
    sim = CrazyflieSim(CFG, Scenario(start=(0.0, 0.0, 1.5), held_until_thrust=True, time_origin="start"))
    sim.command(0.0, 0.0, 0.0, 0.0)
    steps(sim, 1.0, (0.0, 10.0, HOVER, 0.0))   # 10 deg roll, then silence
    return sim


def test_watchdog_levels_after_500_ms_and_cuts_after_2_s():
    sim = hovering_sim()
    assert sim.quad.euler()[0] == pytest.approx(math.radians(10.0), abs=0.01)
    steps(sim, 0.45)
    assert sim.fw.watchdog == "none" and sim.quad.euler()[0] > math.radians(9.0)
    steps(sim, 1.0)                            # 1.45 s without setpoint: levelled, thrust kept
    assert sim.fw.watchdog == "level" and abs(sim.quad.euler()[0]) < math.radians(1.0)
    assert not sim.fw.motors_off and min(sim.quad.motor_thrusts()) > 0.03
    steps(sim, 0.6)                            # 2.05 s: motors off
    assert sim.fw.watchdog == "cutoff" and sim.fw.motors_off
    assert sim.fw.counts["watchdog_level"] == 1 and sim.fw.counts["watchdog_cutoff"] == 1
    z = sim.quad.position[2]
    steps(sim, 0.3)
    assert sim.quad.position[2] < z - 0.1      # falling


def test_after_a_cutoff_thrust_is_locked_again_until_zero_thrust():
    sim = hovering_sim()
    steps(sim, 2.1)
    assert sim.fw.motors_off
    steps(sim, 0.2, (0.0, 0.0, HOVER, 0.0))
    assert sim.fw.motors_off and sim.fw.thrust_locked
    sim.command(0.0, 0.0, 0.0, 0.0)
    steps(sim, 0.2, (0.0, 0.0, HOVER, 0.0))
    assert not sim.fw.motors_off


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", range(4))
def test_non_finite_commands_are_rejected_and_counted(bad, field):
    sim = hovering_sim()
    cmd = [0.0, 0.0, HOVER, 0.0]
    cmd[field] = bad
    steps(sim, 0.3, tuple(cmd))
    assert sim.counts["rejected_nonfinite"] == 30
    assert sim.quad.is_finite()
    assert sim.fw.setpoint.roll == 10.0        # the last good setpoint still stands


def test_out_of_range_commands_are_clamped_like_the_driver():
    counts = new_counts()
    assert cmd_vel_to_setpoint(0, 0, -50, 0, counts).thrust == 0          # max(z, 0)
    assert cmd_vel_to_setpoint(0, 0, 1e9, 0, counts).thrust == 60000      # min(., 60000)
    assert cmd_vel_to_setpoint(0, 0, 36000.9, 0, counts).thrust == 36000  # uint16 cast truncates
    sp = cmd_vel_to_setpoint(75.0, -90.0, 30000, 0, counts)
    assert (sp.roll, sp.pitch) == (-30.0, -30.0)   # clamped; legacy pitch = -linear.x
    assert cmd_vel_to_setpoint(0, 0, 30000, 1e4, counts).yawrate == 200.0
    assert cmd_vel_to_setpoint("x", 0, 0, 0, counts) is None
    assert counts == {"accepted": 5, "rejected_nonfinite": 1, "clamped_thrust": 2, "clamped_angle": 1,
                      "clamped_yaw_rate": 1}


def test_a_negative_thrust_unlocks_like_zero_on_the_real_driver():
    sim = on_floor()
    sim.command(0.0, 0.0, -1.0, 0.0)
    steps(sim, 1.0, (0.0, 0.0, LIFT, 0.0))
    assert sim.quad.position[2] > 0.2


def test_garbage_commands_never_make_the_physics_nan():
    rng = random.Random(7)
    pool = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, 1e-300, -5.0, 65535.0, 70000.0, 89.0, -720.0]
    sim = hovering_sim()
    n = 0
    for k in range(3000):
        if k % 2 == 0:
            sim.command(*(rng.choice(pool) if rng.random() < 0.5 else rng.uniform(-1e5, 1e5) for _ in range(4)))
            n += 1
        sim.step()
        assert sim.quad.is_finite()
    c = sim.counts
    assert c["accepted"] + c["rejected_nonfinite"] == n + 101   # + the hovering_sim() set-up commands
    assert c["rejected_nonfinite"] > 100 and c["clamped_thrust"] > 100 and c["clamped_angle"] > 100
    assert set(COUNTERS) <= set(c)
