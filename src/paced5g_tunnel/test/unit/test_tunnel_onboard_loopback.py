"""The drone's clock in the looped-back command: only onboard_stamp changes, and a payload of
another layout is refused and counted, never patched blindly (paced5g_tunnel.loopback)."""
import io
import struct

import pytest

from paced5g_tunnel import loopback
from paced5g_tunnel.stats import Stats


def payload_of(frame_id=b"world", tail=b""):
    """A ControlStamped serialized by hand (the layout loopback.py assumes) + ``tail``."""
    head = struct.pack("<III", 7, 1700000000, 5) + struct.pack("<I", len(frame_id)) + frame_id
    body = struct.pack("<Q5dBB", 42, 0.29, 0.01, -0.02, 0.0, 1.0 / 30.0, 1, 2) + struct.pack("<II", 0, 0)
    return head + body + tail


def test_the_patch_writes_the_last_8_bytes_only():
    p = payload_of()
    out = loopback.with_onboard_stamp(p, 1700000000.25)
    assert len(out) == len(p) and out[:-8] == p[:-8]
    assert struct.unpack("<II", out[-8:]) == (1700000000, 250000000)
    assert loopback.ros_time(12.9999999999) == (13, 0)          # rounding carries into the seconds


@pytest.mark.parametrize("bad", [payload_of(tail=b"\0"), payload_of()[:-1], payload_of()[:10], b"",
                                 payload_of(frame_id=b"x" * 40)[:-40]])
def test_a_payload_of_another_layout_is_refused_and_counted(bad):
    with pytest.raises(loopback.LoopbackError) as e:
        loopback.with_onboard_stamp(bad, 1.0)
    assert e.value.reason == loopback.BAD_LENGTH
    stats = Stats("onboard", [type("T", (), {"id": 1, "name": "cmd_stamped", "direction": "in"})()])
    assert loopback.with_onboard_stamp(bad, 1.0, drop=lambda r: stats.drop(r, 1)) is None
    assert stats.topics[1].drops == {loopback.BAD_LENGTH: 1}


@pytest.mark.parametrize("t", [-1.0, float("nan"), float("inf"), 2.0 ** 32])
def test_an_onboard_time_that_is_no_ros_time_is_refused(t):
    counted = []
    assert loopback.with_onboard_stamp(payload_of(), t, drop=counted.append) is None
    assert counted == [loopback.BAD_CLOCK]


@pytest.mark.parametrize("frame_id", ["world", "", "a/much/longer/frame_id"])
def test_against_the_generated_class_every_other_field_is_unchanged(frame_id):
    genpy = pytest.importorskip("genpy")
    msgs = pytest.importorskip("paced5g_msgs.msg")
    m = msgs.ControlStamped()
    m.header.seq, m.header.stamp, m.header.frame_id = 3, genpy.Time(1700000123, 456789012), frame_id
    m.seq, m.thrust, m.roll, m.pitch, m.yaw_rate, m.duration = 99, 0.2912, 0.031, -0.017, 0.2, 1.0 / 30.0
    m.mode, m.health = msgs.ControlStamped.MODE_SHIFTED, msgs.ControlStamped.HEALTH_DEGRADED
    buf = io.BytesIO()
    m.serialize(buf)
    raw = buf.getvalue()
    assert loopback.expected_length(raw) == len(raw)
    back = msgs.ControlStamped()
    back.deserialize(loopback.with_onboard_stamp(raw, 1700000123.5))
    assert back.onboard_stamp == genpy.Time(1700000123, 500000000)
    for slot in m.__slots__:
        if slot != "onboard_stamp":
            assert getattr(back, slot) == getattr(m, slot), slot
    assert m.__slots__[-1] == "onboard_stamp"                   # the LAST field, as the patch assumes
