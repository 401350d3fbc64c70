"""Fragmentation and bounded reassembly."""
import os
import random
import tracemalloc

import pytest
from tunnel_testlib import load_params

from paced5g_tunnel import fragment
from paced5g_tunnel.config import TunnelConfig
from paced5g_tunnel.fragment import FRAGMENT_COST, MIN_FRAGMENT, PARTIAL_COST, Reassembler, split


def test_split_sizes():
    assert split(b"", 10) == [b""]
    assert split(b"abc", 10) == [b"abc"]
    parts = split(bytes(range(256)) * 4, 100)
    assert [len(p) for p in parts] == [100] * 10 + [24]
    assert b"".join(parts) == bytes(range(256)) * 4
    with pytest.raises(ValueError):
        split(b"x" * 70000, 1)


def drops():
    out = []
    return out, (lambda tid, reason: out.append((tid, reason)))


def test_any_order_reassembles():
    rng = random.Random(1)
    payload = os.urandom(5000)
    parts = split(payload, 1182)
    got, on_drop = drops()
    r = Reassembler(on_drop=on_drop)
    for trial in range(20):
        order = list(range(len(parts)))
        rng.shuffle(order)
        results = [r.add(("s", trial), 2, i, len(parts), parts[i], 0.0) for i in order]
        assert results[:-1] == [None] * (len(parts) - 1) and results[-1] == payload
    assert len(r) == 0 and r.bytes_held == 0 and got == []


def test_timeout_memory_bound_and_inconsistency_are_counted():
    got, on_drop = drops()
    r = Reassembler(timeout=0.5, max_bytes=3000, max_pending=3, max_message=10000, on_drop=on_drop)
    assert r.add("a", 1, 0, 3, b"x" * 1000, 0.0) is None
    r.expire(0.4)
    assert len(r) == 1
    r.expire(0.6)
    assert len(r) == 0 and got == [(1, "reassembly_timeout")]
    del got[:]
    cost = 1000 + FRAGMENT_COST + PARTIAL_COST
    r.max_bytes = 3 * cost
    for k in range(5):                       # 5 partial messages of 1000 B: bound 3 / 3 x their cost
        r.add(("m", k), 2, 0, 2, b"y" * 1000, 1.0)
    assert len(r) == 3 and r.bytes_held == 3 * cost
    assert got.count((2, "reassembly_overflow")) == 2
    got, on_drop = drops()
    r = Reassembler(max_message=10000, on_drop=on_drop)
    r.add("c", 3, 0, 3, b"z" * 100, 1.0)
    r.add("c", 3, 1, 3, b"z" * 99, 1.0)      # non-last fragments must be equal in size
    assert got == [(3, "bad_fragment")]
    del got[:]
    r.add("d", 3, 0, 3, b"z" * 100, 1.0)
    r.add("d", 3, 0, 3, b"z" * 100, 1.0)     # duplicate index
    r.add("e", 3, 0, 3, b"z" * 100, 1.0)
    r.add("e", 3, 1, 4, b"z" * 100, 1.0)     # count changed
    assert got == [(3, "bad_fragment"), (3, "bad_fragment")]
    del got[:]
    r.add("f", 4, 0, 200, b"w" * 100, 1.0)   # would exceed max_message
    assert got == [(4, "too_large")]


def test_pending_by_topic_and_discard_where():
    got, on_drop = drops()
    r = Reassembler(on_drop=on_drop)
    r.add(("s1", 1), 2, 0, 2, b"a" * 40, 0.0)
    r.add(("s1", 5), 3, 0, 3, b"b" * 50, 0.0)
    r.add(("s2", 1), 3, 0, 3, b"c" * 50, 0.0)
    assert r.pending_by_topic() == {2: (1, 40), 3: (2, 100)}
    r.discard_where(lambda k: k[0] == "s1", "session_retired")
    assert sorted(got) == [(2, "session_retired"), (3, "session_retired")]
    assert r.pending_by_topic() == {3: (1, 50)}


# issue #13 item 6: a fragment count the maximum message size cannot need

MIB = 1 << 20


def traced_growth(feed):
    """Memory still allocated after ``feed()`` [B], by tracemalloc."""
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        keep = feed()
        return tracemalloc.get_traced_memory()[0] - before, keep
    finally:
        tracemalloc.stop()


def test_an_insiders_fragment_count_of_65535_costs_no_memory():
    """One authentic fragment per message, each claiming 65535 fragments: it was 512 KiB per
    partial message (a list of 65535 slots), 32 MiB for the 64 the bound allows."""
    got, on_drop = drops()

    def feed():
        r = Reassembler(max_bytes=MIB, max_pending=64, max_message=65536, on_drop=on_drop)
        for k in range(200):
            r.add(("s", k), 2, k % 2 * 65534, 65535, b"q", 0.0)   # 1 B: 65534 x 1 B "fits" 64 KiB
        return r

    grown, r = traced_growth(feed)
    assert grown < 64 * 1024, grown
    assert len(r) == 0 and len(got) == 200 and set(got) == {(2, "too_large"), (2, "bad_fragment")}


def test_fragments_within_the_count_cap_stay_inside_the_memory_bound():
    """The worst an insider can do within the cap: many partial messages of the shortest
    fragments, 3 MiB fed against a 1 MiB bound; memory held stays under the bound."""
    got, on_drop = drops()
    count = fragment.max_fragments(65536)
    chunk = b"z" * MIN_FRAGMENT

    def feed():
        r = Reassembler(max_bytes=MIB, max_pending=64, max_message=65536, on_drop=on_drop)
        for k in range(3 * MIB // (MIN_FRAGMENT * (count - 1))):
            for i in range(count - 1):            # never the last one: nothing completes
                r.add(("s", k), 3, i, count, chunk, 0.0)
        return r

    grown, r = traced_growth(feed)
    assert r.bytes_held <= MIB and grown <= MIB, (r.bytes_held, grown)
    assert got and set(got) == {(3, "reassembly_overflow")}


def test_the_count_is_capped_by_the_maximum_message_size():
    got, on_drop = drops()
    r = Reassembler(max_message=65536, on_drop=on_drop)
    cap = fragment.max_fragments(65536)
    assert cap == 65536 // MIN_FRAGMENT
    assert r.add("a", 2, cap, cap + 1, b"x", 0.0) is None            # the last one of too many
    assert r.add("b", 2, 0, 100, b"x" * 1182, 0.0) is None           # 99 x 1182 B > 64 KiB
    assert r.add("c", 2, 0, 3, b"x" * (MIN_FRAGMENT - 1), 0.0) is None   # a non-last fragment too short
    assert r.add("d", 2, 3, 3, b"x", 0.0) is None                    # index outside the count
    assert got == [(2, "too_large"), (2, "too_large"), (2, "bad_fragment"), (2, "bad_fragment")]
    assert len(r) == 0 and r.bytes_held == 0
    payload = os.urandom(65536)                                      # the largest message still passes
    parts = split(payload, MIN_FRAGMENT)
    out = [r.add("e", 2, i, len(parts), p, 0.0) for i, p in enumerate(parts)]
    assert out[-1] == payload and r.bytes_held == 0


def test_the_smallest_configurable_datagram_still_carries_a_minimum_fragment():
    for insecure in (False, True):
        d = dict(load_params("edge"), max_datagram=128, insecure=insecure)
        assert TunnelConfig.from_dict(d).fragment_size >= MIN_FRAGMENT
