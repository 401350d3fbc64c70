"""The crazyflie_ros ``cmd_vel`` convention and Förster's thrust map (ROS-free).

One place for the conversion between the MPC's input u = [F N, phi_d rad, theta_d rad] and
the ``geometry_msgs/Twist`` the Crazyflie ROS driver takes, used by the onboard tunnel endpoint
(edge command -> cmd_vel) and by the simulator (cmd_vel -> physics).

cmd_vel fields (crazyflie_ros ``crazyflie_server``):
  linear.x  desired pitch [deg]; positive accelerates toward +x world at yaw 0. The driver
            negates it for the firmware's legacy frame, and the firmware's legacy pitch
            negates it back, so the net effect is the model's theta_d.
  linear.y  desired roll [deg]; positive accelerates toward -y world (ZYX Euler, Z up), the
            model's phi_d.
  linear.z  thrust as the 16-bit motor command shared by the four motors, 0..60000
            (the driver clamps to 60000).
  angular.z yaw rate [deg/s], CLOCKWISE seen from above positive: the driver passes it on
            unchanged and the firmware's legacy RPYT commander inverts it (docs/sources.md#crazyflie-yaw),
            so a counter-clockwise (ENU, positive) yaw rate r goes out as -degrees(r).

Tilt and heading: the MPC's model has no yaw; its (phi_d, theta_d) are the tilt of the thrust axis
as the ZYX angles of a drone at yaw 0 (the world-frame tilt). The firmware tracks roll and pitch in
the drone's own heading, so the conversion rotates them by the drone's measured ``yaw`` first
(:func:`paced5g_msgs.rotations.tilt_to_body`): a drone at yaw 90 deg still accelerates where the MPC meant.

Per-motor thrust (Förster 2015, ETH thesis; docs/sources.md#crazyflie): f[N] = A c^2 + B c + C, c the
16-bit command.
"""
import math

from paced5g_msgs.rotations import tilt_to_body

FORSTER_A = 2.130295e-11
FORSTER_B = 1.032633e-6
FORSTER_C = 5.484560e-4
N_MOTORS = 4
PWM_MAX_DRIVER = 60000.0  # crazyflie_ros clamps linear.z to [0, 60000]
PWM_MAX = 65535.0         # 16-bit motor command
ANGLE_MAX_DEG = 30.0      # firmware/driver roll and pitch limit (docs/sources.md#crazyflie)
YAW_RATE_MAX_DEG = 200.0  # yaw rate limit [deg/s]: the crazyflie_ros driver's documented range (paced5g_sim.driver)


def pwm_to_motor_thrust(pwm):
    """Thrust of one motor [N] for a 16-bit command (0 means the motor is off)."""
    c = min(max(float(pwm), 0.0), PWM_MAX)
    if c <= 0.0:
        return 0.0
    return FORSTER_A * c * c + FORSTER_B * c + FORSTER_C


def motor_thrust_to_pwm(f):
    """Inverse of :func:`pwm_to_motor_thrust`, clamped to [0, PWM_MAX]."""
    f = float(f)
    if not f > FORSTER_C:  # also catches NaN
        return 0.0
    disc = FORSTER_B * FORSTER_B - 4.0 * FORSTER_A * (FORSTER_C - f)
    c = (-FORSTER_B + math.sqrt(disc)) / (2.0 * FORSTER_A)
    return min(c, PWM_MAX)


def thrust_to_pwm(total_thrust):
    """Collective thrust F [N] -> the common motor command (equal split over four motors)."""
    return motor_thrust_to_pwm(float(total_thrust) / N_MOTORS)


def pwm_to_thrust(pwm):
    """Common motor command -> collective thrust F [N]."""
    return N_MOTORS * pwm_to_motor_thrust(pwm)


def command_to_twist_fields(thrust, roll, pitch, yaw_rate=0.0, yaw=0.0):
    """u = (F [N], phi_d [rad], theta_d [rad], yaw rate [rad/s, ENU: counter-clockwise positive])
    -> cmd_vel fields, for a drone whose measured heading is ``yaw`` [rad].

    (phi_d, theta_d) are world-frame tilts (the model's, at yaw 0), rotated here into the drone's
    heading; ``yaw`` 0 leaves them as they are. Returns a dict with keys ``linear_x``,
    ``linear_y``, ``linear_z``, ``angular_z``, in the driver's units and signs, clamped to its
    limits (the yaw rate too: the driver passes any value on, and an authentic but wrong 1e9 rad/s
    would spin the drone). Non-finite inputs raise ValueError: the caller must count and drop such
    a command rather than send it to the motors.
    """
    vals = (thrust, roll, pitch, yaw_rate, yaw)
    if not all(math.isfinite(float(v)) for v in vals):
        raise ValueError("non-finite command %r" % (vals,))
    if yaw:
        roll, pitch = tilt_to_body(roll, pitch, yaw)
    clamp = lambda v, lim: min(max(v, -lim), lim)  # noqa: E731
    return {
        "linear_x": clamp(math.degrees(pitch), ANGLE_MAX_DEG),
        "linear_y": clamp(math.degrees(roll), ANGLE_MAX_DEG),
        "linear_z": min(thrust_to_pwm(thrust), PWM_MAX_DRIVER),
        "angular_z": clamp(-math.degrees(yaw_rate), YAW_RATE_MAX_DEG),
    }


def twist_fields_to_command(linear_x, linear_y, linear_z, angular_z):
    """cmd_vel fields -> (F [N], phi_d [rad], theta_d [rad] in the drone's heading, yaw rate [rad/s,
    counter-clockwise positive]), no clamping."""
    return (pwm_to_thrust(linear_z), math.radians(linear_y), math.radians(linear_x), -math.radians(angular_z))
