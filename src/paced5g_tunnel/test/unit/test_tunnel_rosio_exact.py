"""Issue #13 item 6: a payload is republished raw only if it is exactly one serialization of its
type (rosio.Layout): no trailing bytes, no string cut at the end, valid UTF-8 in strings."""
import random

import pytest
from tunnel_testlib import wait_until

pytest.importorskip("genpy")
pytest.importorskip("nav_msgs.msg")
pytest.importorskip("paced5g_msgs.msg")

from test_tunnel_roundtrip_msgs import DOWN, UP, fill  # noqa: E402

from paced5g_tunnel import rosio  # noqa: E402

TYPES = sorted(set(UP + DOWN + ["std_msgs/String", "std_msgs/Empty", "std_msgs/UInt8MultiArray"]))


def codec(typ):
    return rosio.GenpyCodec(rosio.message_class(typ))


@pytest.mark.parametrize("typ", TYPES)
@pytest.mark.parametrize("n_array", [0, 1, 5])
def test_every_serialization_passes_and_every_trailing_byte_or_cut_is_refused(typ, n_array):
    c = codec(typ)
    rng = random.Random(hash((typ, n_array)) & 0xFFFF)
    payload = c.encode(fill(c.cls(), rng, n_array))
    c.layout.check(payload)
    assert c.decode(payload) == c.cls().deserialize(payload)
    assert c.checker().decode(payload) is payload
    for extra in (b"\x00", b"\x01\x02\x03", b"\x00" * 64):
        with pytest.raises(rosio.PayloadError):
            c.decode(payload + extra)
        with pytest.raises(rosio.PayloadError):
            c.checker().decode(payload + extra)
    for n in range(len(payload)):
        with pytest.raises(rosio.PayloadError):
            c.layout.check(payload[:n])


def string_payload(raw):
    return len(raw).to_bytes(4, "little") + raw


@pytest.mark.parametrize("raw", [b"\xff", b"abc\xc3", b"\xed\xa0\x80", b"\xc0\xaf", b"ok\x80ok"])
def test_invalid_utf8_in_a_string_is_refused(raw):
    """genpy decodes these with U+FFFD in place of the bad bytes; a subscriber of the raw bytes
    would see other text than the tunnel decoded."""
    c = codec("std_msgs/String")
    assert "\ufffd" in c.cls().deserialize(string_payload(raw)).data
    with pytest.raises(rosio.PayloadError):
        c.decode(string_payload(raw))
    assert c.decode(string_payload("ÅÖ ok".encode())).data == "ÅÖ ok"


def test_a_string_cut_at_the_end_of_the_buffer_is_refused():
    """genpy slices past the end without complaint when the string is the last field."""
    c = codec("std_msgs/String")
    cut = (10).to_bytes(4, "little") + b"abc"
    assert c.cls().deserialize(cut).data == "abc"
    with pytest.raises(rosio.PayloadError):
        c.decode(cut)


def test_a_huge_array_count_is_refused_without_walking_it():
    c = codec("paced5g_msgs/TunnelStats")
    payload = bytearray(c.encode(c.cls()))
    at = 12 + 4 + 4 + 4 + 8              # seq, stamp; frame_id, endpoint, peer (empty); peer_last_seen
    payload[at:at + 4] = (0xFFFFFFFF).to_bytes(4, "little")
    with pytest.raises(rosio.PayloadError):
        c.decode(bytes(payload))


def test_header_stamp_ns_reads_bytes_4_to_12():
    c = codec("nav_msgs/Odometry")
    m = c.cls()
    m.header.stamp.secs, m.header.stamp.nsecs = 1766361600, 123456789
    assert rosio.header_stamp_ns(c.encode(m)) == 1766361600123456789
    assert rosio.header_stamp_ns(b"short") == 0


def test_through_the_endpoints_trailing_bytes_are_counted_and_never_handed_on(make_pair):
    """An authentic payload with trailing bytes (a buggy or compromised peer) was delivered; now
    it is a counted ``decode`` drop, on both the decoding and the checking-only codec."""
    def codecs(cfg):
        cs = rosio.codecs_for(cfg.topics)
        return {tid: (c.checker() if cfg.role == "edge" else c) for tid, c in cs.items()}

    p = make_pair(codecs=codecs)
    odom, cmd = codec("nav_msgs/Odometry"), codec("paced5g_msgs/ControlStamped")
    bo, bc = odom.encode(odom.cls()), cmd.encode(cmd.cls())
    for payload in (bo + b"\x00", bo[:-1]):
        p.onboard.send(2, payload)
    p.edge.send(1, bc + b"junk")
    p.onboard.send(2, bo)
    p.edge.send(1, bc)
    assert p.got_edge.wait_for(1) and p.got_onboard.wait_for(1)
    assert wait_until(lambda: p.edge.stats.topics[2].drops["decode"] == 2)
    assert wait_until(lambda: p.onboard.stats.topics[1].drops["decode"] == 1)
    assert p.got_edge.payloads() == [bo] and p.got_edge.items[0][1] == bo     # the checker hands on the bytes
    assert [o for _, o, _, _ in p.got_onboard.items] == [cmd.cls().deserialize(bc)]
