"""ROS glue of the motion-capture path, both ends (needs the message modules; publishers need a node).

The simulator's bridge side (:class:`BridgeOutputs`: poses as vicon_bridge publishes them,
``vicon/<body>/<body>`` TransformStamped with child_frame_id ``vicon/<body>/<body>``, or
PoseStamped on ``mocap/<body>/pose``) and mocap_to_odometry's two ends (:func:`pose_of` reads
either message type, :func:`fill_odometry` writes a
:class:`paced5g_sim.mocap_odometry.OdometryOut`).
"""
import rospy
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry

MESSAGE_TYPES = {"transform": TransformStamped, "pose": PoseStamped}


def bridge_topic(output, body):
    """The topic a bridge publishes ``body`` on (the defaults mocap_to_odometry reads)."""
    return "vicon/%s/%s" % (body, body) if output == "transform" else "mocap/%s/pose" % body


class BridgeOutputs:
    """The simulator's bridge publishers, one per body as it first appears, messages refilled."""

    def __init__(self, output):
        self.output = output
        self.cls = MESSAGE_TYPES[output]
        self.pubs, self.msgs = {}, {}

    def publish(self, stamp, poses):
        """``poses`` from :meth:`paced5g_sim.mocap.Mocap.bridge_poses`; ``stamp`` a rospy.Time."""
        for name, pos, q, err in poses:
            if name not in self.pubs:
                topic = bridge_topic(self.output, name)
                self.pubs[name] = rospy.Publisher(topic, self.cls, queue_size=10)
                msg = self.msgs[name] = self.cls()
                msg.header.frame_id = "world"
                if self.output == "transform":
                    msg.child_frame_id = topic
            msg = self.msgs[name]
            msg.header.stamp = stamp + rospy.Duration.from_sec(err) if err else stamp
            if self.output == "transform":
                t, o = msg.transform.translation, msg.transform.rotation
            else:
                t, o = msg.pose.position, msg.pose.orientation
            t.x, t.y, t.z = pos
            o.w, o.x, o.y, o.z = q
            self.pubs[name].publish(msg)


def pose_of(msg):
    """(stamp [s], position (3), quaternion (x, y, z, w)) of a TransformStamped or PoseStamped."""
    tr = getattr(msg, "transform", None)
    if tr is not None:
        p, o = tr.translation, tr.rotation
    else:
        p, o = msg.pose.position, msg.pose.orientation
    return msg.header.stamp.to_sec(), (p.x, p.y, p.z), (o.x, o.y, o.z, o.w)


def new_odometry(child, frame_id="world"):
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child
    return msg


def fill_odometry(msg, out):
    """Fill an Odometry from an OdometryOut (in place; returns it). Inactive: pose.covariance[0] = -1."""
    msg.header.stamp = rospy.Time.from_sec(out.stamp)
    msg.child_frame_id = out.child
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = out.position
    o = pose.orientation
    o.x, o.y, o.z, o.w = out.orientation
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = out.velocity
    cov = [0.0] * 36
    if out.active:
        cov[0], cov[7], cov[14] = out.position_var
        cov[21] = cov[28] = cov[35] = out.orientation_var
    else:
        cov[0] = -1.0
    msg.pose.covariance = cov
    tcov = [0.0] * 36
    for i in range(3):
        for j in range(3):
            tcov[6 * i + j] = out.velocity_cov[3 * i + j]
    msg.twist.covariance = tcov
    return msg
