"""The one quaternion <-> Euler conversion of the workspace (ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)).

Quaternions are in geometry_msgs/Quaternion order (x, y, z, w) everywhere; a caller that keeps
them as (w, x, y, z) (the simulator's rigid-body state) reorders at the call.
"""
import math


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
