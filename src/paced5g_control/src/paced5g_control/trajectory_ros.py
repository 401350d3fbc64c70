"""The trajectory generator's outgoing message (ROS glue, no master needed): a sampled horizon
into one ReferenceHorizon that is refilled every tick.

Building 76 ReferencePoint sub-messages (each with a Point and two Vector3) from numpy rows cost
~0.5 ms per tick, more than sampling and serialising together (bench/bench_producers.py);
refilling the same objects with plain floats costs a tenth of it. rospy serialises a message
inside ``publish()`` before returning, so the reuse is safe. The topic's contract is unchanged.
"""
from paced5g_msgs.msg import ReferenceHorizon, ReferencePoint


def horizon_msg(dt, shape):
    """An empty ReferenceHorizon (frame ``world``) for :func:`fill_horizon`."""
    m = ReferenceHorizon(dt=dt, shape=shape)
    m.header.frame_id = "world"
    return m


def fill_horizon(m, stamp, positions, velocities, accelerations):
    """Refill ReferenceHorizon ``m``: header.stamp ``stamp`` (points[0]'s time), one point per
    row of the three (n, 3) arrays (points added or dropped when n changed). Returns ``m``."""
    n = len(positions)
    pts = m.points
    if len(pts) != n:
        del pts[n:]
        pts.extend(ReferencePoint() for _ in range(n - len(pts)))
    m.header.stamp = stamp
    for pt, p, v, a in zip(pts, positions.tolist(), velocities.tolist(), accelerations.tolist()):
        q = pt.position
        q.x, q.y, q.z = p
        q = pt.velocity
        q.x, q.y, q.z = v
        q = pt.acceleration
        q.x, q.y, q.z = a
    return m
