"""The datagram header and control record: layout, round trip, every malformation named."""
import struct

import pytest

from paced5g_tunnel import wire


def test_header_round_trip_and_layout():
    h = wire.pack_header(wire.FLAG_UP, 7, 2, 5, 0x0102030405060708, 99, -5)
    assert len(h) == wire.HEADER_LEN == 34
    assert h[:2] == b"P5" and h[2] == 2 and h[3] == wire.FLAG_UP
    assert struct.unpack(">H", h[4:6])[0] == 7
    assert struct.unpack(">Q", h[18:26])[0] == 99
    got = wire.unpack_header(h + b"body")
    assert got == wire.Header(wire.FLAG_UP, 7, 2, 5, 0x0102030405060708, 99, -5)


@pytest.mark.parametrize("mutate, reason", [
    (lambda h: h[:10], "truncated"),
    (lambda h: b"XX" + h[2:], "bad_magic"),
    (lambda h: h[:2] + b"\x01" + h[3:], "bad_version"),                     # v1 (before #13)
    (lambda h: h[:3] + b"\x80" + h[4:], "bad_header"),                       # unknown flag
    (lambda h: h[:3] + bytes([wire.FLAG_CONTROL]) + h[4:], "bad_header"),    # control on a data topic
    (lambda h: h[:8] + b"\x00\x00" + h[10:], "bad_header"),                  # frag_count 0
    (lambda h: h[:6] + b"\x00\x05" + h[8:], "bad_header"),                   # index >= count
    (lambda h: h[:18] + b"\x00" * 8 + h[26:], "bad_header"),                 # seq 0
])
def test_malformed_headers_are_named(mutate, reason):
    h = wire.pack_header(0, 3, 1, 4, 1, 10, 0)
    with pytest.raises(wire.HeaderError) as e:
        wire.unpack_header(mutate(h))
    assert e.value.reason == reason


def test_control_must_be_topic_zero_single_fragment():
    with pytest.raises(wire.HeaderError):
        wire.unpack_header(wire.pack_header(wire.FLAG_CONTROL, 0, 0, 2, 1, 1, 0))
    with pytest.raises(wire.HeaderError):
        wire.unpack_header(wire.pack_header(0, 0, 0, 1, 1, 1, 0))  # topic 0 without the flag
    assert wire.unpack_header(wire.pack_header(wire.FLAG_CONTROL, 0, 0, 1, 1, 1, 0)).topic_id == 0
    # control nonces hold the instance id and a 32-bit seq: a larger control seq is malformed
    assert wire.unpack_header(wire.pack_header(wire.FLAG_CONTROL, 0, 0, 1, 1, 2 ** 32 - 1, 0)).seq == 2 ** 32 - 1
    with pytest.raises(wire.HeaderError):
        wire.unpack_header(wire.pack_header(wire.FLAG_CONTROL, 0, 0, 1, 1, 2 ** 32, 0))
    assert wire.unpack_header(wire.pack_header(0, 3, 0, 1, 1, 2 ** 32, 0)).seq == 2 ** 32   # data: 64-bit


def test_control_record_round_trip_and_rejects():
    b = wire.pack_control(True, 11, 22, 33, 44, 55)
    assert len(b) == wire.CONTROL_LEN == 41
    assert wire.unpack_control(b) == wire.Control(True, 11, 22, 33, 44, 55)
    assert wire.unpack_control(wire.pack_control(False, 1, 0, 0, 0)).reply_requested is False
    assert wire.unpack_control(wire.pack_control(False, 1, 0, 0, 0)).paired == 0
    for bad in (b[:-1], b + b"\0", b"\x02" + b[1:]):
        with pytest.raises(wire.HeaderError) as e:
            wire.unpack_control(bad)
        assert e.value.reason == "bad_control"
