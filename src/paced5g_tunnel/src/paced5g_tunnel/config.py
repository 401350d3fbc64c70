"""The tunnel's settings, parsed and checked from the node's ``~`` parameters (ROS-free).

config/edge.yaml and config/onboard.yaml hold them under the node name ``udp_tunnel``; the
topic tables of the two files must describe the same topics with the same ids (the endpoints
compare a digest of them during the handshake and refuse a peer that differs).

Both are read the workspace's one way (:mod:`paced5g_msgs.params`): an unknown key is an error
naming its section (``udp_tunnel`` or ``topics[i]``), each value is cast like its default.
"""
import hashlib
import struct
from dataclasses import dataclass, field

from paced5g_msgs.params import Params, from_mapping
from paced5g_tunnel import crypto, wire

ROLES = ("edge", "onboard")
DIRECTIONS = ("out", "in")

# IPv6 (40 B) + UDP (8 B) inside the smallest MTU every IPv6 path must carry (RFC 8200).
DEFAULT_MAX_DATAGRAM = 1280 - 40 - 8


@dataclass
class TopicSpec:
    """One tunnelled topic: ``out`` = subscribed locally and sent, ``in`` = received and published."""

    id: int
    name: str
    type: str
    direction: str
    queue_size: int = 10
    rate_limit: float = 0.0     # [messages/s], 0: none (applied where the message enters the tunnel or leaves it)
    latest_only: bool = False   # "in": never publish a message older than one already published
    subscribe: bool = True      # "out": False if the node itself feeds it (the onboard cmd_old loop-back)
    direct_publish: bool = False  # "in": publish synchronously from the receive thread (no rospy queue
                                  # thread: less CPU and latency; but a subscriber that stops reading
                                  # stalls the whole receive path once its TCP buffer is full)
    md5: str = ""               # ROS message md5sum, filled in by the node when it loads the class

    def flow(self, role):
        """"down" (edge -> onboard) or "up" (onboard -> edge)."""
        sending = self.direction == "out"
        return "down" if sending == (role == "edge") else "up"


@dataclass
class TunnelConfig(Params):
    SECTION = "udp_tunnel"

    role: str
    topics: list
    listen: tuple = None        # (host, port) to bind; edge default 0.0.0.0:47000, onboard 0.0.0.0:0
    peer: tuple = None          # (host, port) the onboard endpoint dials (required for onboard)
    key_file: str = ""
    key_env: str = "PACED5G_TUNNEL_KEY"
    link: str = ""              # this drone/edge pair's name, the same at both ends, in the key schedule
                                # (crypto.py): needed only where several pairs share one key
    insecure: bool = False
    max_datagram: int = DEFAULT_MAX_DATAGRAM   # UDP payload bytes, sent and accepted
    max_message: int = 1 << 16                 # largest serialized message [B]
    reassembly_timeout: float = 0.5            # [s]
    reassembly_max_bytes: int = 1 << 20        # [B] held for all partial messages together
    reassembly_max_pending: int = 64           # partial messages held
    replay_window: int = 1024                  # datagrams (>= 64)
    keepalive_period: float = 0.5              # [s] onboard ping period (the edge answers)
    rebind_after: float = 5.0                  # [s] onboard: new source port after this long unanswered (0: never)
    stats_period: float = 1.0                  # [s]
    socket_buffer: int = 1 << 22               # SO_RCVBUF / SO_SNDBUF request [B]
    # onboard only
    command_topic: str = "cmd_stamped"
    loopback_topic: str = "cmd_old"
    cmd_vel_topic: str = "cmd_vel"
    unlock_rate: float = 10.0                  # [Hz] zero-thrust cmd_vel until the first command (0: off)
    failsafe: dict = field(default_factory=dict)   # paced5g_tunnel.failsafe.FailsafeParams
    freshness: dict = field(default_factory=dict)  # paced5g_tunnel.freshness.FreshnessParams
    clock_offset: float = 0.0                  # [s] tests only: emulates a drone PC whose clock is this far off

    @property
    def fragment_size(self):
        """Message bytes carried by one datagram."""
        return self.max_datagram - wire.HEADER_LEN - (0 if self.insecure else crypto.TAG_LEN)

    def topic(self, name):
        for t in self.topics:
            if t.name == name:
                return t
        return None

    @classmethod
    def from_dict(cls, d=None, section=None):
        """Build from the ``~`` parameter dict; ValueError with a readable message if invalid.

        ``listen`` and ``peer`` are "host:port" strings in the file and (host, port) here.
        """
        d = dict(d or {})
        role = d.get("role")
        if role not in ROLES:
            raise ValueError("~role must be one of %s, got %r" % (ROLES, role))
        d["topics"] = parse_topics(d.get("topics"), role)
        listen = d.pop("listen", "")
        peer = d.pop("peer", "")
        cfg = from_mapping(cls, d, section or cls.SECTION)
        cfg.listen = parse_address(listen) if listen else (("0.0.0.0", 47000) if role == "edge" else ("0.0.0.0", 0))
        cfg.peer = parse_address(peer) if peer else None
        cfg.check()
        return cfg

    def check(self):
        if self.role == "onboard" and self.peer is None:
            raise ValueError("the onboard endpoint needs ~peer (host:port of the edge or link emulator)")
        if len(self.link) > 64 or not all(c.isascii() and (c.isalnum() or c in "-_.") for c in self.link):
            raise ValueError("link must be at most 64 letters, digits, '-', '_' or '.', got %r" % (self.link,))
        if not 128 <= self.max_datagram <= 65507:
            raise ValueError("max_datagram must be in [128, 65507], got %d" % self.max_datagram)
        if self.replay_window < 64:
            raise ValueError("replay_window must be >= 64, got %r" % (self.replay_window,))
        if self.keepalive_period <= 0 or self.stats_period <= 0 or self.reassembly_timeout <= 0:
            raise ValueError("keepalive_period, stats_period and reassembly_timeout must be positive")
        if self.role == "onboard":
            cmd = self.topic(self.command_topic)
            back = self.topic(self.loopback_topic)
            if cmd is None or cmd.direction != "in":
                raise ValueError("onboard: command_topic %r must be an 'in' topic" % self.command_topic)
            if back is None or back.direction != "out" or back.subscribe or back.type != cmd.type:
                raise ValueError("onboard: loopback_topic %r must be an 'out' topic of the command's type "
                                 "with subscribe: false" % self.loopback_topic)


def parse_topics(items, role):
    if not items:
        raise ValueError("~topics is empty: nothing to tunnel")
    topics, ids, names = [], set(), set()
    for i, item in enumerate(items):
        try:
            t = from_mapping(TopicSpec, item, "topics[%d]" % i)
        except TypeError as e:   # a required key (id, name, type, direction) is missing
            raise ValueError("topics[%d]: %s" % (i, e)) from None
        if t.direction not in DIRECTIONS:
            raise ValueError("topics[%d] (%s): direction must be 'out' or 'in'" % (i, t.name))
        if not (isinstance(t.id, int) and 1 <= t.id <= 0xFFFF):
            raise ValueError("topics[%d] (%s): id must be an integer in 1..65535" % (i, t.name))
        if t.id in ids or t.name in names:
            raise ValueError("topics[%d]: duplicate id %d or name %r" % (i, t.id, t.name))
        if not isinstance(t.type, str) or t.type.count("/") != 1:
            raise ValueError("topics[%d] (%s): type must be 'package/Message'" % (i, t.name))
        ids.add(t.id)
        names.add(t.name)
        topics.append(t)
    return topics


def topic_table_digest(topics, role):
    """64-bit digest of what both endpoints must agree on: id, name, type, md5 and flow."""
    h = hashlib.sha256(b"paced5g-tunnel topics v1\n")
    for t in sorted(topics, key=lambda t: t.id):
        h.update(("%d %s %s %s %s\n" % (t.id, t.name, t.type, t.md5, t.flow(role))).encode("utf-8"))
    return struct.unpack(">Q", h.digest()[:8])[0]


def parse_address(text):
    """"host:port" or "[v6]:port" -> (host, port)."""
    s = str(text).strip()
    host, sep, port = s.rpartition(":")
    if not sep or not host:
        raise ValueError("address %r is not host:port" % (text,))
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        port = int(port)
    except ValueError:
        raise ValueError("address %r: port is not a number" % (text,)) from None
    if not 0 <= port <= 65535:
        raise ValueError("address %r: port out of range" % (text,))
    return host, port

