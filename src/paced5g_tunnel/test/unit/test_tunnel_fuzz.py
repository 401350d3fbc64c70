"""Fuzzing the receive path: > 100,000 generated datagrams, no exception escapes, nothing that
was not made with the key is ever accepted, and the endpoint still works afterwards.

The bulk is a seeded mutation loop over real captured datagrams (fast, reproducible); hypothesis
adds structure-aware inputs (every header field) and checks the parsers on arbitrary bytes.
Inputs go to ``Endpoint._handle`` (the unwrapped receive path), so an escaping exception fails
the test instead of being counted as an internal error.
"""
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tunnel_testlib import wait_until

from paced5g_tunnel import wire
from paced5g_tunnel.crypto import Keyring

ODOM, OBST, CMD, CMD_OLD = 2, 3, 1, 4
N_MUTATIONS = 100000
_HDR = struct.Struct(">2sBBHHHQQq")
HYPO = settings(max_examples=1000, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))


@pytest.fixture
def captured(make_pair):
    """A confirmed pair whose relay holds back the onboard's data datagrams (none delivered)."""
    p = make_pair()
    p.relay.hold_up = True
    rng = random.Random(3)
    sizes = [rng.choice([60, 700, 3000]) for _ in range(12)]
    for i, n in enumerate(sizes):
        p.onboard.send(ODOM, bytes(rng.getrandbits(8) for _ in range(n)))
        p.onboard.send(CMD_OLD, b"cmd-%d" % i)
    n_data = sum(3 if n > 1182 else 1 for n in sizes) + 12
    assert wait_until(lambda: sum(wire.unpack_header(d).topic_id != 0 for d in p.relay.up) == n_data)
    originals = list(p.relay.up)
    return p, originals


def feed(ep, data, now=None):
    with ep._rx_lock:
        ep._handle(data, ("127.0.0.1", 9), ep.clock() if now is None else now)


def mutate(rng, d, corpus):
    op = rng.randrange(9)
    b = bytearray(d)
    if op == 0:                                   # flip 1..8 random bits
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif op == 1:                                 # overwrite a run of bytes
        i = rng.randrange(len(b))
        for j in range(i, min(len(b), i + rng.randint(1, 16))):
            b[j] = rng.getrandbits(8)
    elif op == 2:                                 # truncate
        b = b[:rng.randrange(len(b))]
    elif op == 3:                                 # extend
        b += bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 64)))
    elif op == 4:                                 # splice header of one onto body of another
        other = rng.choice(corpus)
        cut = rng.randrange(1, min(len(b), len(other)))
        b = b[:cut] + bytearray(other[cut:])
    elif op == 5:                                 # rewrite one header field, keep the rest
        h = list(_HDR.unpack(bytes(b[:wire.HEADER_LEN])))
        k = rng.randrange(1, 9)                   # version, flags, topic, index, count, session, seq, time
        h[k] = rng.getrandbits({1: 8, 2: 8, 3: 16, 4: 16, 5: 16, 6: 64, 7: 64, 8: 63}[k])
        b = bytearray(_HDR.pack(*h)) + b[wire.HEADER_LEN:]
    elif op == 6:                                 # a fresh sequence number on a captured body
        seq = struct.unpack(">Q", bytes(b[18:26]))[0]
        b[18:26] = struct.pack(">Q", seq + rng.randint(1, 5000))
    elif op == 7:                                 # random bytes behind a well-formed magic
        b = bytearray(b"P5\x01") + bytearray(rng.getrandbits(8) for _ in range(rng.randint(0, 200)))
    else:                                         # pure noise
        b = bytearray(rng.getrandbits(8) for _ in range(rng.randint(0, 1300)))
    return bytes(b)


def test_mutation_fuzz_of_captured_datagrams(captured):
    p, originals = captured
    ep = p.edge
    originals_set = set(originals)
    rng = random.Random(20240601)
    base_msgs = len(p.got_edge.items)
    tried = 0
    while tried < N_MUTATIONS:
        d = mutate(rng, rng.choice(originals), originals)
        if d in originals_set:
            continue                               # an exact original was made with the key
        feed(ep, d)
        tried += 1
    assert len(p.got_edge.items) == base_msgs      # zero accepted
    assert ep.stats.drops["internal_error"] == 0
    assert ep.reasm.bytes_held <= ep.cfg.reassembly_max_bytes
    print("fuzz drops by reason:", dict(ep.stats.drops))
    # the endpoint is unharmed: the untouched originals still go through
    for d in originals:
        p.relay.inject_up(d)
    assert p.got_edge.wait_for(base_msgs + 24)


def test_keyed_garbage_cannot_crash_or_exhaust_the_endpoint(captured):
    """Datagrams sealed WITH the key but with random inner structure (a buggy or compromised
    peer): bad control records, inconsistent fragments, junk payloads."""
    p, _ = captured
    ep = p.edge
    sid, cipher = p.onboard._tx_session, p.onboard._tx_cipher          # the live traffic session
    inst, ctl = p.onboard.instance, Keyring(p.onboard.keyring._psk).control("up")   # and instance
    rng = random.Random(5)
    seq = 1 << 40                                   # ahead of the real sender, inside no window
    for _ in range(20000):
        seq += 1
        control = rng.random() < 0.2
        topic = 0 if control else rng.choice([ODOM, OBST, CMD_OLD, CMD, 500])
        count = 1 if control else rng.choice([1, 1, 2, 3, 70, 65535])
        idx = 0 if control else rng.randrange(count)
        body = bytes(rng.getrandbits(8) for _ in range(rng.choice([0, 1, wire.CONTROL_LEN, 100, 1182])))
        flags = wire.FLAG_UP | (wire.FLAG_CONTROL if control else 0)
        if control:
            cseq = (1 << 31) + (seq & 0xFFFFFF)            # ahead of the real sender too
            hdr = wire.pack_header(flags, topic, idx, count, inst, cseq, rng.getrandbits(63))
            feed(ep, hdr + ctl.seal(cseq, hdr, body))
            continue
        hdr = wire.pack_header(flags, topic, idx, count, sid, seq, rng.getrandbits(63))
        feed(ep, hdr + cipher.seal(seq, hdr, body))
        assert ep.reasm.bytes_held <= ep.cfg.reassembly_max_bytes
        assert len(ep.reasm) <= ep.cfg.reassembly_max_pending
    assert ep.stats.drops["internal_error"] == 0
    assert ep.sessions.current.sid == sid           # garbage control records did not hijack the session
    ep.reasm.expire(ep.clock() + 10.0)
    assert ep.reasm.bytes_held == 0


headers = st.builds(
    wire.pack_header,
    flags=st.integers(0, 255), topic_id=st.integers(0, 65535), frag_index=st.integers(0, 65535),
    frag_count=st.integers(0, 65535), session=st.integers(0, 2 ** 64 - 1), seq=st.integers(0, 2 ** 64 - 1),
    time_ns=st.integers(-2 ** 63, 2 ** 63 - 1))


@HYPO
@given(hdr=headers, body=st.binary(max_size=1400))
def test_structured_datagrams_are_never_accepted(make_pair_once, hdr, body):
    p = make_pair_once
    n = len(p.got_edge.items)
    feed(p.edge, hdr + body)
    assert len(p.got_edge.items) == n


@HYPO
@given(hdr=headers, body=st.binary(max_size=64))
def test_structured_datagrams_with_the_live_session_id_are_never_accepted(make_pair_once, hdr, body):
    p = make_pair_once
    h = bytearray(hdr)
    h[10:18] = struct.pack(">Q", p.onboard._tx_session)
    h[3] = (h[3] | wire.FLAG_UP) & ~wire.FLAG_INSECURE & 0xFF
    n = len(p.got_edge.items)
    feed(p.edge, bytes(h) + body)
    assert len(p.got_edge.items) == n


@HYPO
@given(data=st.binary(max_size=200))
def test_parsers_raise_only_their_own_error(data):
    for parse in (wire.unpack_header, wire.unpack_control):
        try:
            parse(data)
        except wire.HeaderError as e:
            assert e.reason in ("truncated", "bad_magic", "bad_version", "bad_header", "bad_control")


@pytest.fixture(scope="module")
def make_pair_once():
    """One confirmed pair shared by the hypothesis tests (module scope: hypothesis calls the
    test body thousands of times)."""
    import tunnel_testlib as lib

    from paced5g_tunnel import keyfile
    from paced5g_tunnel.endpoint import Endpoint

    key = keyfile.generate_key()
    got_e = lib.Collector()
    e = Endpoint(lib.make_config("edge", listen="127.0.0.1:0"), key, handler=got_e).start()
    o = Endpoint(lib.make_config("onboard", listen="127.0.0.1:0", peer="127.0.0.1:%d" % e.address[1]), key).start()
    pair = lib.Pair(e, o, None, got_e, None)
    assert wait_until(pair.confirmed)
    yield pair
    pair.close()
