"""The few ROS-dependent pieces the node needs: message classes, the genpy codec, conversions.

Imports genpy and message packages only when called, so the rest of the package stays usable
without ROS. Payloads are the messages' own ROS serialization (what TCPROS carries), never pickle.
"""
import importlib
from io import BytesIO


def message_class(type_name):
    """"pkg/Message" -> the generated genpy class (ImportError/AttributeError if unknown)."""
    pkg, _, name = type_name.partition("/")
    return getattr(importlib.import_module(pkg + ".msg"), name)


class GenpyCodec:
    """ROS serialization of one message type."""

    def __init__(self, cls):
        self.cls = cls
        self.md5 = cls._md5sum

    def decode(self, payload):
        msg = self.cls()
        msg.deserialize(payload)
        return msg

    def encode(self, msg):
        buf = BytesIO()
        msg.serialize(buf)
        return buf.getvalue()


def codecs_for(topics):
    """{topic id: GenpyCodec}; also fills each TopicSpec's md5 (it is part of the topic digest)."""
    out = {}
    for t in topics:
        c = GenpyCodec(message_class(t.type))
        t.md5 = c.md5
        out[t.id] = c
    return out


def stats_message(snapshot, stamp):
    """The dict of Endpoint.snapshot() -> paced5g_msgs/TunnelStats."""
    from paced5g_msgs.msg import TopicStats, TunnelStats

    msg = TunnelStats()
    msg.header.stamp = stamp
    for k in ("endpoint", "peer", "peer_last_seen", "drop_reasons", "drop_counts"):
        setattr(msg, k, snapshot[k])
    msg.topics = [TopicStats(**t) for t in snapshot["topics"]]
    return msg


def twist_class():
    from geometry_msgs.msg import Twist

    return Twist


def twist(fields):
    """cmd_vel field dict (crazyflie_cmd) -> geometry_msgs/Twist."""
    m = twist_class()()
    m.linear.x = fields["linear_x"]
    m.linear.y = fields["linear_y"]
    m.linear.z = fields["linear_z"]
    m.angular.z = fields["angular_z"]
    return m
