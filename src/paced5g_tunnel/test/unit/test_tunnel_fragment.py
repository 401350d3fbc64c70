"""Fragmentation and bounded reassembly."""
import os
import random

import pytest

from paced5g_tunnel.fragment import Reassembler, split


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
    for k in range(5):                       # 5 partial messages of 1000 B: bound 3 / 3000 B
        r.add(("m", k), 2, 0, 2, b"y" * 1000, 1.0)
    assert len(r) <= 3 and r.bytes_held <= 3000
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
    r.add(("s1", 1), 2, 0, 2, b"a" * 10, 0.0)
    r.add(("s1", 5), 3, 0, 3, b"b" * 20, 0.0)
    r.add(("s2", 1), 3, 0, 3, b"c" * 20, 0.0)
    assert r.pending_by_topic() == {2: (1, 10), 3: (2, 40)}
    r.discard_where(lambda k: k[0] == "s1", "session_retired")
    assert sorted(got) == [(2, "session_retired"), (3, "session_retired")]
    assert r.pending_by_topic() == {3: (1, 20)}
