"""The onboard clock written into a looped-back command (ROS-free, on the serialized bytes).

cmd_old goes back up as the received bytes, so the stamp and every other field stay bit-identical;
only ``ControlStamped.onboard_stamp``, the message's LAST field (ROS ``time``: uint32 secs, uint32
nsecs, little-endian), is overwritten with the drone's clock at receipt. The payload's length is
checked against the message layout first (Header: seq u32, stamp 2 x u32, frame_id u32 length +
bytes; then seq u64, five float64, mode u8, health u8, onboard_stamp 2 x u32), so a payload of
another layout is refused, never patched blindly. A unit test checks this layout against the
generated class.
"""
import math
import struct

_FRAME_ID_LEN = struct.Struct("<I")
_FRAME_ID_AT = 12                    # Header seq (4) + stamp (8)
_AFTER_FRAME_ID = 8 + 5 * 8 + 1 + 1 + 8
_TIME = struct.Struct("<II")

BAD_LENGTH = "bad_length"            # the payload is not a ControlStamped of this layout
BAD_CLOCK = "bad_clock"              # the onboard time is not representable as a ROS time


class LoopbackError(ValueError):
    """Why a payload was not patched: ``reason`` is the drop counter's name."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


def expected_length(payload):
    """The length a ControlStamped with this payload's frame_id has (None if too short to tell)."""
    if len(payload) < _FRAME_ID_AT + _FRAME_ID_LEN.size:
        return None
    (n,) = _FRAME_ID_LEN.unpack_from(payload, _FRAME_ID_AT)
    return _FRAME_ID_AT + _FRAME_ID_LEN.size + n + _AFTER_FRAME_ID


def ros_time(t):
    """(secs, nsecs) of ``t`` [s]; LoopbackError outside [0, 2^32) s."""
    if not (math.isfinite(t) and 0.0 <= t < 4294967296.0):
        raise LoopbackError(BAD_CLOCK, "onboard time %r is not a ROS time" % (t,))
    secs = int(math.floor(t))
    nsecs = int(round((t - secs) * 1e9))
    if nsecs >= 1000000000:
        secs, nsecs = secs + 1, nsecs - 1000000000
    return secs, nsecs


def with_onboard_stamp(payload, t, drop=None):
    """``payload`` (a serialized ControlStamped) with onboard_stamp = ``t`` [s]. If its length does
    not match the layout or ``t`` is not a ROS time: None after ``drop(reason)`` (the counter) when
    ``drop`` is given, else LoopbackError."""
    try:
        payload = bytes(payload)
        n = expected_length(payload)
        if n is None or n != len(payload):
            raise LoopbackError(BAD_LENGTH, "payload of %d bytes is not a ControlStamped (expected %s)"
                                % (len(payload), n))
        return payload[:-_TIME.size] + _TIME.pack(*ros_time(t))
    except LoopbackError as e:
        if drop is None:
            raise
        drop(e.reason)
        return None
