"""The yaw hold: the MPC's model has no yaw, so yaw is held apart, at ``mpc.yaw_setpoint``.

The paper holds yaw at 0 and the model (eqs. 1-4) has none; on a real drone nothing else keeps the
heading, and the tilt commands, world-frame in the model, are rotated into the drone's measured
heading on board (paced5g_msgs.crazyflie_cmd). A P loop on the yaw rate is enough: the firmware
integrates the rate into its own yaw setpoint and tracks it, and the link's delay (~0.1 s closed
loop) leaves a phase margin of about 55 deg at the default gain (1.5 1/s: a 30 deg error decays
with a time constant of ~0.7 s).

Signs: the rate is ENU (counter-clockwise positive, ControlStamped.yaw_rate); the Crazyflie's
inverted legacy yaw input is handled once, in paced5g_msgs.crazyflie_cmd.
"""
import math


def wrap(angle):
    """``angle`` [rad] in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_rate_command(yaw, setpoint, gain, rate_max):
    """The yaw rate [rad/s, ENU] that turns a drone at ``yaw`` toward ``setpoint`` [rad] the short
    way round: ``gain`` [1/s] times the wrapped error, clamped to +-``rate_max`` [rad/s]. A
    non-finite yaw gives 0 (the firmware then holds the heading it has)."""
    if not math.isfinite(yaw):
        return 0.0
    r = gain * wrap(setpoint - yaw)
    return min(max(r, -rate_max), rate_max)
