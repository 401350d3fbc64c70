"""The tunnel's datagram layout, version 2 (ROS-free). The README's "Wire format" describes it.

Every datagram is ``header (34 B) | body``. The header travels in clear but is authenticated
(it is the AEAD's associated data); the body is the AEAD ciphertext of one fragment of one
ROS-serialized message, or of a control record, followed by the 16-byte tag.

All integers are big-endian (network order):

    off len field
     0   2  magic        b"P5"
     2   1  version      2 (1: before issue #13; refused)
     3   1  flags        FLAG_CONTROL | FLAG_UP | FLAG_INSECURE; other bits must be 0
     4   2  topic_id     1..65535 for data (from the YAML topic table); 0 for control
     6   2  frag_index   0..frag_count-1
     8   2  frag_count   >= 1 (1: the message fits in one datagram)
    10   8  session      control: the sender's instance id (random per start); data: the
                         traffic session of the pairing (derived, see crypto.py); selects the key
    18   8  seq          per-session datagram counter from 1; the AEAD nonce; replay window
                         (control records: < 2^32, the nonce holds the instance id too)
    26   8  time_ns      sender's wall clock when sent [ns since the Unix epoch]; authenticated:
                         the onboard endpoint compares a command's with the present (freshness.py)

Fragments of one message carry consecutive ``seq`` values, so the message is identified by
``(session, seq - frag_index)``; that number also orders messages on latest-only topics.
"""
import struct
from collections import namedtuple

MAGIC = b"P5"
VERSION = 2

FLAG_CONTROL = 0x01   # body is a control record (keepalive / handshake), topic_id 0
FLAG_UP = 0x02        # sent by the onboard endpoint (onboard -> edge); clear: edge -> onboard
FLAG_INSECURE = 0x04  # body is not encrypted (only with the explicit ``insecure`` setting)
FLAGS_KNOWN = FLAG_CONTROL | FLAG_UP | FLAG_INSECURE

CONTROL_TOPIC = 0
SEQ_MAX = (1 << 64) - 1
CONTROL_SEQ_MAX = (1 << 32) - 1   # control nonces are instance id (8 B) | seq (4 B)

_HEADER = struct.Struct(">2sBBHHHQQq")
HEADER_LEN = _HEADER.size  # 34

Header = namedtuple("Header", "flags topic_id frag_index frag_count session seq time_ns")


class HeaderError(ValueError):
    """A datagram whose header is malformed; ``reason`` is the drop-counter name."""

    def __init__(self, reason):
        ValueError.__init__(self, reason)
        self.reason = reason


def pack_header(flags, topic_id, frag_index, frag_count, session, seq, time_ns):
    return _HEADER.pack(MAGIC, VERSION, flags, topic_id, frag_index, frag_count, session, seq, time_ns)


def unpack_header(data):
    """Parse and sanity-check the header of ``data`` (bytes of any length >= HEADER_LEN).

    Raises HeaderError with a counter name; never anything else for any input.
    """
    if len(data) < HEADER_LEN:
        raise HeaderError("truncated")
    magic, version, flags, topic_id, idx, count, session, seq, time_ns = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise HeaderError("bad_magic")
    if version != VERSION:
        raise HeaderError("bad_version")
    if flags & ~FLAGS_KNOWN:
        raise HeaderError("bad_header")
    control = bool(flags & FLAG_CONTROL)
    if control != (topic_id == CONTROL_TOPIC) or count == 0 or idx >= count or (control and count != 1):
        raise HeaderError("bad_header")
    if seq == 0 or (control and seq > CONTROL_SEQ_MAX):
        raise HeaderError("bad_header")
    return Header(flags, topic_id, idx, count, session, seq, time_ns)


# Control record (body of a FLAG_CONTROL datagram), 41 bytes:
#   kind u8 (bit 0: the receiver should answer), digest u64 (topic-table digest),
#   challenge u64 (a fresh nonce the sender asks to be echoed; 0: none),
#   echo u64 (the peer's nonce being answered; in a pairing: the peer's nonce of the pairing),
#   echo_time i64 (time_ns of the datagram this one answers, 0: none),
#   paired u64 (the sender's own nonce of its pairing with the receiver, 0: not paired)
# The handshake (session.py): the onboard endpoint's records carry a challenge c_O; the edge
# answers an unpaired one with (echo=c_O, challenge=c_E, paired=0); the onboard endpoint pairs on
# that and confirms with (echo=c_E, paired=c_O); both then carry (echo=theirs, paired=ours).
_CONTROL = struct.Struct(">BQQQqQ")
CONTROL_LEN = _CONTROL.size
KIND_REPLY_REQUESTED = 0x01

Control = namedtuple("Control", "reply_requested digest challenge echo echo_time paired")


def pack_control(reply_requested, digest, challenge, echo, echo_time, paired=0):
    kind = KIND_REPLY_REQUESTED if reply_requested else 0
    return _CONTROL.pack(kind, digest, challenge, echo, echo_time, paired)


def unpack_control(body):
    """Parse a control record; HeaderError("bad_control") if malformed."""
    if len(body) != CONTROL_LEN:
        raise HeaderError("bad_control")
    kind, digest, challenge, echo, echo_time, paired = _CONTROL.unpack(body)
    if kind & ~KIND_REPLY_REQUESTED:
        raise HeaderError("bad_control")
    return Control(bool(kind & KIND_REPLY_REQUESTED), digest, challenge, echo, echo_time, paired)
