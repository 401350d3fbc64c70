"""The few ROS-dependent pieces the node needs: message classes, the genpy codec, conversions.

Imports genpy and message packages only when called, so the rest of the package stays usable
without ROS. Payloads are the messages' own ROS serialization (what TCPROS carries), never pickle.

A received payload is republished as the same bytes, so it must be exactly one serialization
of its type before it is: genpy's ``deserialize`` ignores trailing bytes, accepts a string cut
short at the end of the buffer and replaces invalid UTF-8 (a local subscriber would then see
other bytes, or other text, than the tunnel checked). :class:`Layout` walks the payload by the
type's field layout (lengths, counts, strict UTF-8 in strings) without building the message,
and refuses anything else; the codecs run it first. Where the node only republishes bytes (the
edge), the walk replaces the genpy decode: ~2 us instead of ~13 us for an Odometry.
"""
import importlib
import struct
from io import BytesIO

_PRIMITIVE_SIZE = {"bool": 1, "int8": 1, "uint8": 1, "byte": 1, "char": 1, "int16": 2, "uint16": 2,
                   "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8,
                   "time": 8, "duration": 8}
_BYTE_ARRAYS = ("uint8", "char")   # genpy: bytes, no text
_U32 = struct.Struct("<I")
# layout operations: (kind, argument)
_FIXED, _STRING, _COUNTED, _STRINGS, _MESSAGES = range(5)


class PayloadError(ValueError):
    """A payload that is not exactly one serialization of its message type."""


def message_class(type_name):
    """"pkg/Message" -> the generated genpy class (ImportError/AttributeError if unknown)."""
    pkg, _, name = type_name.partition("/")
    return getattr(importlib.import_module(pkg + ".msg"), name)


class Layout:
    """The serialized layout of one message type, compiled once from its genpy class; ``check``
    raises PayloadError unless a payload is exactly one serialization of it."""

    def __init__(self, cls):
        self.ops, self.min_size = _compile(cls)

    def check(self, payload):
        n = len(payload)
        try:
            end = _walk(self.ops, payload, 0, n)
        except (struct.error, UnicodeDecodeError) as e:
            raise PayloadError("malformed payload: %s" % (e,)) from None
        if end != n:
            raise PayloadError("payload of %d bytes: the message ends at byte %d" % (n, end))


def _compile(cls):
    """(ops, minimum size) of a genpy message class; consecutive fixed runs are merged."""
    ops = []

    def fixed(size):
        if ops and ops[-1][0] == _FIXED:
            ops[-1] = (_FIXED, ops[-1][1] + size)
        elif size:
            ops.append((_FIXED, size))

    for typ in cls._slot_types:
        base, array, length = typ, False, None
        if typ.endswith("]"):
            base, _, n = typ[:-1].partition("[")
            array, length = True, int(n) if n else None
        if base == "Header":
            base = "std_msgs/Header"
        if base in _PRIMITIVE_SIZE:
            size = _PRIMITIVE_SIZE[base]
            if not array:
                fixed(size)
            elif length is not None:
                fixed(size * length)
            else:
                ops.append((_COUNTED, 1 if base in _BYTE_ARRAYS else size))
            continue
        if base == "string":
            if not array:
                ops.append((_STRING, None))
            elif length is not None:
                ops.extend([(_STRING, None)] * length)
            else:
                ops.append((_STRINGS, None))
            continue
        sub_ops, sub_min = _compile(message_class(base))
        sub_fixed = sub_ops[0][1] if len(sub_ops) == 1 and sub_ops[0][0] == _FIXED else (0 if not sub_ops else None)
        if not array:
            for op in sub_ops:
                fixed(op[1]) if op[0] == _FIXED else ops.append(op)
        elif length is not None:
            for _ in range(length):
                for op in sub_ops:
                    fixed(op[1]) if op[0] == _FIXED else ops.append(op)
        elif sub_fixed is not None:
            ops.append((_COUNTED, sub_fixed))
        else:
            ops.append((_MESSAGES, (sub_ops, sub_min)))
    minimum = sum(op[1] if op[0] == _FIXED else 4 for op in ops)
    return ops, minimum


def _walk(ops, buf, pos, n):
    """The end of the message that starts at ``pos``; raises on a count or length past ``n``."""
    for kind, arg in ops:
        if kind == _FIXED:
            pos += arg
            continue
        (count,) = _U32.unpack_from(buf, pos)
        pos += 4
        if kind == _STRING:
            end = pos + count
            if end > n:
                raise PayloadError("a string runs past the end of the payload")
            buf[pos:end].decode("utf-8")
            pos = end
        elif kind == _COUNTED:
            pos += count * arg
        elif kind == _STRINGS:
            if count * 4 > n - pos:
                raise PayloadError("an array count runs past the end of the payload")
            pos = _walk([(_STRING, None)] * count, buf, pos, n)
        else:
            sub_ops, sub_min = arg
            if count * max(1, sub_min) > n - pos:
                raise PayloadError("an array count runs past the end of the payload")
            for _ in range(count):
                pos = _walk(sub_ops, buf, pos, n)
        if pos > n:
            raise PayloadError("the payload ends inside the message")
    return pos


class GenpyCodec:
    """ROS serialization of one message type; ``decode`` refuses an inexact payload (Layout)."""

    def __init__(self, cls):
        self.cls = cls
        self.md5 = cls._md5sum
        self.layout = Layout(cls)

    def decode(self, payload):
        self.layout.check(payload)
        msg = self.cls()
        msg.deserialize(payload)
        return msg

    def checker(self):
        """A codec whose ``decode`` only checks the layout and returns the payload itself: for a
        receiver that republishes the bytes and never reads a field."""
        return _Checked(self.layout)

    def encode(self, msg):
        buf = BytesIO()
        msg.serialize(buf)
        return buf.getvalue()


class _Checked:
    __slots__ = ("layout",)

    def __init__(self, layout):
        self.layout = layout

    def decode(self, payload):
        self.layout.check(payload)
        return payload


def codecs_for(topics):
    """{topic id: GenpyCodec}; also fills each TopicSpec's md5 (it is part of the topic digest)."""
    out = {}
    for t in topics:
        c = GenpyCodec(message_class(t.type))
        t.md5 = c.md5
        out[t.id] = c
    return out


def header_stamp_ns(payload):
    """header.stamp [ns] of a serialized stamped message (bytes 4..12: uint32 secs, nsecs, little
    endian after the uint32 seq), without decoding it; 0 if the payload is shorter."""
    if len(payload) < 12:
        return 0
    secs, nsecs = _STAMP.unpack_from(payload, 4)
    return secs * 1000000000 + nsecs


_STAMP = struct.Struct("<II")


class BoundedWrites:
    """A queue-less rospy Publisher (``direct_publish``: written from the tunnel's receive thread)
    whose write to each subscriber waits at most ``timeout`` seconds (the node uses 0: never).

    rospy writes a queue-less publish to every subscriber's TCP socket with a blocking sendall,
    so one subscriber that stops reading (a hung pod, a stuck rosbag) would stall the tunnel's
    whole receive path, every topic and the keepalive answers with it, once that socket's
    buffers are full; one that reads slower than the rate would pace it. With a send timeout on
    each connection the write raises instead; rospy's publish loop then drops that connection
    (its subscriber reconnects) and the receive thread goes on. A write fails only on a full
    socket buffer, hundreds of kB (hundreds of odometry messages) behind: such a subscriber has
    nothing current to lose. Any wait above 0 would let a slow subscriber pace the receive
    thread by that much per message. Connections are armed when rospy replaces its list (it
    copies it on every change), so a publish checks one identity.
    """

    def __init__(self, pub, timeout):
        self.pub = pub
        self.timeout = float(timeout)
        self._armed = None

    def publish(self, msg):
        conns = self.pub.impl.connections
        if conns is not self._armed:
            for c in conns:
                sock = getattr(c, "socket", None)
                if sock is not None and sock.gettimeout() is None:
                    sock.settimeout(self.timeout)
            self._armed = conns
        self.pub.publish(msg)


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
