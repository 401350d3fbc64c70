"""Issue #13 item 5, the mechanisms behind flood resistance (the rates are bench_tunnel.py --flood's):
no key derivation for a forgery, the pairing's traffic handled first, the rest bounded and shed."""
import os
import random
import socket

import pytest
from tunnel_syncworld import SyncWorld

from paced5g_tunnel import crypto, endpoint, wire

ODOM = 2


@pytest.fixture
def world(key):
    w = SyncWorld(key)
    assert w.run_until(w.paired, 2.0) is not None
    yield w
    w.close()


def forgeries(n, live_sid, rng):
    """Well-formed headers and lengths, random session ids (a few with the live one), no key."""
    out = []
    for i in range(n):
        control = i % 2 == 0
        sid = live_sid if i % 10 == 1 else rng.getrandbits(64)
        flags = wire.FLAG_UP | (wire.FLAG_CONTROL if control else 0)
        hdr = wire.pack_header(flags, 0 if control else ODOM, 0, 1, sid, rng.getrandbits(31) + 1, 0)
        out.append(hdr + os.urandom(wire.CONTROL_LEN + 16 if control else 200))
    return out


def test_forgeries_cost_no_key_derivation(world, monkeypatch):
    derived = []
    real = crypto.hkdf_sha256
    monkeypatch.setattr(crypto, "hkdf_sha256", lambda *a, **k: derived.append(a) or real(*a, **k))
    atk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        dgrams = forgeries(2000, world.onboard._tx_session, random.Random(3))
        for k in range(0, len(dgrams), 50):       # 45 outside the pairing a wake-up: none shed
            for d in dgrams[k:k + 50]:
                atk.sendto(d, world.edge.address)
            world.settle()
    finally:
        atk.close()
    drops = world.edge.stats.drops
    assert derived == []
    # data of random sessions: no cryptography; control records and the live sid: one AEAD open
    assert drops["unknown_session"] == 800 and drops["auth"] == 1000 + 200 and drops["shed"] == 0
    assert world.got_edge.items == []
    world.onboard.send(ODOM, b"still flowing")
    world.advance(0.01)
    assert world.got_edge.payloads() == [b"still flowing"]


def test_the_pairing_is_read_first_and_the_rest_is_bounded_then_shed(world):
    atk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(4)
    seen_at_delivery = []
    handler = world.edge.handler
    world.edge.handler = lambda *a: seen_at_delivery.append(dict(world.edge.stats.drops)) or handler(*a)
    try:
        for i in range(300):    # control records of random instances (an AEAD open each) and data
            control = i % 3 != 0
            hdr = wire.pack_header(wire.FLAG_UP | (wire.FLAG_CONTROL if control else 0), 0 if control else ODOM,
                                   0, 1, rng.getrandbits(64), 1, 0)
            atk.sendto(hdr + os.urandom(wire.CONTROL_LEN + 16), world.edge.address)
        world.onboard.send(ODOM, b"legit, behind 300 forgeries")
        world.relay.pump(world.clock.t)
        assert world.edge.poll(0.5) == 301                              # one wake-up reads all of them
    finally:
        atk.close()
    drops = world.edge.stats.drops
    assert world.got_edge.payloads() == [b"legit, behind 300 forgeries"]
    assert seen_at_delivery[0].get("auth", 0) == 0                      # handled before any forgery
    assert endpoint._DEFER_MAX == 64 and drops["shed"] == 300 - 64             # the first 64 looked at:
    assert drops["auth"] + drops["unknown_session"] == 64 and drops["auth"] == 42   # 42 control, 22 data
