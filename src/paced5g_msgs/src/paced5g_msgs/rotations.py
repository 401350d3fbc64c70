"""The one quaternion <-> Euler conversion of the workspace (ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)).

Quaternions are in geometry_msgs/Quaternion order (x, y, z, w) everywhere; a caller that keeps
them as (w, x, y, z) (the simulator's rigid-body state) reorders at the call.
"""
import math

QUATERNION_NORM_TOL = 0.01  # |q| may deviate this much from 1 (float32 round trips); more is corrupt


def quaternion_to_euler_zyx(x, y, z, w):
    """(roll, pitch, yaw) [rad] of a unit quaternion (x, y, z, w)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def euler_zyx_to_quaternion(roll, pitch, yaw=0.0):
    """(x, y, z, w) of the ZYX Euler angles [rad]; inverse of :func:`quaternion_to_euler_zyx`."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rotate_to_world(x, y, z, w, v):
    """``R v``: a vector given in the body frame of attitude (x, y, z, w), in the world frame.

    nav_msgs/Odometry states its twist in ``child_frame_id`` (the body); the paper's estimator
    wants world-frame velocity. This and :func:`rotate_to_body` are the one conversion.
    """
    vx, vy, vz = v
    # v' = v + 2 w (q x v) + 2 q x (q x v), q = (x, y, z): the unit quaternion's rotation
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def rotate_to_body(x, y, z, w, v):
    """``R^T v``: a world-frame vector in the body frame of attitude (x, y, z, w)."""
    return rotate_to_world(-x, -y, -z, w, v)


def tilt_to_body(roll, pitch, yaw):
    """The world-frame tilt (roll, pitch) [rad], ZYX angles of a drone at yaw 0, as the roll and
    pitch of the same thrust axis for a drone whose heading is ``yaw`` [rad].

    The MPC's model has no yaw: its attitude and tilt commands are those of a drone at yaw 0. The
    thrust axis R e3 = [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)] is rotated by
    -yaw about Z and decomposed again, exactly (not a small-angle rotation of the angles).
    """
    cr = math.cos(roll)
    bx, by, bz = cr * math.sin(pitch), -math.sin(roll), cr * math.cos(pitch)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = c * bx + s * by, -s * bx + c * by
    return math.asin(max(-1.0, min(1.0, -y))), math.atan2(x, bz)


def tilt_to_world(roll, pitch, yaw):
    """Inverse of :func:`tilt_to_body`: a yawed drone's ZYX (roll, pitch) as the world-frame tilt
    (the model's roll and pitch at yaw 0) of the same thrust axis."""
    return tilt_to_body(roll, pitch, -yaw)
