"""What the crazyflie_ros driver does to a ``cmd_vel`` before it reaches the firmware (ROS-free).

crazyflie_ros ``cmdVelChanged``: roll = linear.y, pitch = -linear.x (the firmware's legacy
pitch is nose-up positive), yawrate = angular.z, thrust = min(max(linear.z, 0), 60000) cast
to uint16. The firmware then negates the legacy pitch back, so at yaw 0 a positive linear.x
accelerates toward +x world and a positive linear.y (roll) toward -y (see
paced5g_msgs.crazyflie_cmd, the one conversion shared with the onboard tunnel). The yaw rate goes
on unchanged, and the firmware inverts it (paced5g_sim.firmware): a positive angular.z turns the
drone clockwise seen from above.

Bad commands, and what happens to them here (each case counted in ``counts``):
  * any non-finite field (NaN, +-inf): REJECTED, the whole command is dropped and does not
    feed the setpoint watchdog. The real chain has no defined behaviour for it (a NaN
    thrust is undefined in the driver's uint16 cast; NaN angles would reach the PID), so
    the only safe model is to refuse it.
  * thrust < 0 or > 60000: CLAMPED to [0, 60000] as the driver does (so a negative thrust
    is a zero-thrust command, which also releases the firmware thrust lock, as on the real
    drone). Fractions are truncated like the driver's uint16 cast (not counted).
  * |roll|, |pitch| > angle_max (30 deg): CLAMPED. The real driver and firmware pass such
    angles on; the simulator limits them to the range the driver documents and the MPC's
    constraints respect, because beyond it the real drone flips and the physics here would
    not be the real one. The count makes any such command visible.
  * |yaw rate| > yaw_rate_max (200 deg/s, the driver's documented range): CLAMPED likewise.
"""
import math
from collections import namedtuple

from paced5g_msgs.crazyflie_cmd import ANGLE_MAX_DEG, PWM_MAX_DRIVER

# The legacy CRTP setpoint the firmware receives: degrees, legacy (nose-up) pitch, uint16 thrust.
LegacySetpoint = namedtuple("LegacySetpoint", "roll pitch yawrate thrust")

COUNTERS = ("accepted", "rejected_nonfinite", "clamped_thrust", "clamped_angle", "clamped_yaw_rate")


def new_counts():
    return dict.fromkeys(COUNTERS, 0)


def _clamp(v, lim):
    return -lim if v < -lim else (lim if v > lim else v)


def cmd_vel_to_setpoint(linear_x, linear_y, linear_z, angular_z, counts,
                        angle_max=ANGLE_MAX_DEG, yaw_rate_max=200.0):
    """cmd_vel fields -> LegacySetpoint, or None if the command is rejected. Updates ``counts``."""
    try:
        vals = [float(linear_x), float(linear_y), float(linear_z), float(angular_z)]
    except (TypeError, ValueError):
        vals = [math.nan]
    if not all(math.isfinite(v) for v in vals):
        counts["rejected_nonfinite"] += 1
        return None
    pitch_deg, roll_deg, thrust, yawrate = vals
    if thrust < 0.0 or thrust > PWM_MAX_DRIVER:
        counts["clamped_thrust"] += 1
        thrust = min(max(thrust, 0.0), PWM_MAX_DRIVER)
    if abs(roll_deg) > angle_max or abs(pitch_deg) > angle_max:
        counts["clamped_angle"] += 1
        roll_deg, pitch_deg = _clamp(roll_deg, angle_max), _clamp(pitch_deg, angle_max)
    if abs(yawrate) > yaw_rate_max:
        counts["clamped_yaw_rate"] += 1
        yawrate = _clamp(yawrate, yaw_rate_max)
    counts["accepted"] += 1
    return LegacySetpoint(roll_deg, -pitch_deg, yawrate, int(thrust))
