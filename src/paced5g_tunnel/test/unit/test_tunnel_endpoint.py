"""Two real endpoints on loopback sockets (with a relay standing in for the 5G link / NAT):
handshake, delivery, replay, reordering, tampering, floods, restarts, NAT moves."""
import os
import random
import socket
import struct
import threading
import time

import pytest
from tunnel_testlib import Collector, make_config, wait_until

from paced5g_tunnel import keyfile, wire
from paced5g_tunnel.endpoint import Endpoint

ODOM, OBST, CMD, CMD_OLD = 2, 3, 1, 4   # topic ids of config/*.yaml


def header_of(d):
    return wire.unpack_header(d)


def data_datagrams(recorded, topic_id):
    return [d for d in recorded if header_of(d).topic_id == topic_id]


def drops(ep, reason, topic_id=None):
    if topic_id is None:
        return ep.stats.drops[reason]
    return ep.stats.topics[topic_id].drops[reason]


def test_handshake_then_messages_both_ways_including_fragmented(make_pair):
    p = make_pair()
    big = os.urandom(20000)              # 17 fragments of 1182 B
    assert p.onboard.send(ODOM, b"odometry-1")
    assert p.onboard.send(ODOM, big)
    assert p.edge.send(CMD, b"command-1")
    assert p.got_edge.wait_for(2) and p.got_onboard.wait_for(1)
    assert p.got_edge.payloads("uav/odometry") == [b"odometry-1", big]
    assert p.got_onboard.payloads("cmd_stamped") == [b"command-1"]
    # NAT-friendly: the edge answers to the address it heard from (the relay), not a configured one
    assert p.edge.peer_addr == p.relay.address
    n1, n2 = [d.number for _, _, _, d in p.got_edge.items]
    assert n2 > n1
    assert p.edge.stats.topics[ODOM].packets == 1 + 17
    assert p.edge.stats.total_drops() == 0 and p.onboard.stats.total_drops() == 0


def test_edge_sends_nothing_before_an_authenticated_peer(key):
    ep = Endpoint(make_config("edge", listen="127.0.0.1:0"), key)
    try:
        assert ep.send(CMD, b"x") is False
        assert drops(ep, "no_peer", CMD) == 1
        with pytest.raises(KeyError):
            ep.send(ODOM, b"x")          # an 'in' topic cannot be sent
    finally:
        ep.close()


def test_refuses_to_run_without_key_unless_insecure():
    with pytest.raises(ValueError):
        Endpoint(make_config("edge", listen="127.0.0.1:0"), None)
    ep = Endpoint(make_config("edge", listen="127.0.0.1:0", insecure=True), None)
    ep.close()


def test_replayed_datagrams_are_rejected(make_pair):
    p = make_pair()
    p.onboard.send(ODOM, b"once")
    p.onboard.send(CMD_OLD, b"loop-back")
    assert p.got_edge.wait_for(2)
    recorded = [d for d in p.relay.up if header_of(d).topic_id in (ODOM, CMD_OLD)]
    controls = [d for d in p.relay.up if header_of(d).topic_id == 0]   # handshake and keepalives
    assert len(recorded) == 2 and controls
    for d in recorded + controls:
        p.relay.inject_up(d)
    assert wait_until(lambda: drops(p.edge, "replay") == len(recorded) + len(controls))
    assert len(p.got_edge.items) == 2


def test_reordered_packets_on_a_latest_only_topic_never_go_out_of_order(make_pair):
    p = make_pair()
    rng = random.Random(7)
    p.relay.hold_up = True
    sizes = [rng.choice([50, 3000]) for _ in range(60)]    # some messages need 3 fragments
    for i, n in enumerate(sizes):
        p.onboard.send(ODOM, struct.pack(">I", i) + b"o" * n)
        p.onboard.send(CMD_OLD, struct.pack(">I", i))        # not latest-only: all must arrive
    assert wait_until(lambda: len(data_datagrams(p.relay.up, ODOM)) == sum(1 + (n > 1000) * 2 for n in sizes))
    assert wait_until(lambda: len(data_datagrams(p.relay.up, CMD_OLD)) == 60)
    batch = data_datagrams(p.relay.up, ODOM) + data_datagrams(p.relay.up, CMD_OLD)
    rng.shuffle(batch)
    base = p.edge.stats.datagrams
    for d in batch:
        p.relay.inject_up(d)
    odom = p.edge.stats.topics[ODOM]
    assert wait_until(lambda: p.edge.stats.datagrams - base >= len(batch))
    order = [struct.unpack(">I", x[:4])[0] for x in p.got_edge.payloads("uav/odometry")]
    assert order == sorted(order) and len(set(order)) == len(order)
    assert order[-1] == 59                      # the newest always gets through
    assert odom.drops["stale"] > 0              # the shuffle did reorder
    assert sorted(struct.unpack(">I", x)[0] for x in p.got_edge.payloads("cmd_old")) == list(range(60))


@pytest.mark.parametrize("size", [40, 2500])
def test_a_tampered_byte_anywhere_is_rejected(make_pair, size):
    p = make_pair()
    p.relay.hold_up = True
    p.onboard.send(ODOM, os.urandom(size))
    n_frag = 1 if size < 1000 else 3
    assert wait_until(lambda: len(data_datagrams(p.relay.up, ODOM)) == n_frag)
    originals = data_datagrams(p.relay.up, ODOM)
    tampered = []
    for d in originals:
        for i in range(len(d)):
            for mask in (0x01, 0x80):
                tampered.append(d[:i] + bytes([d[i] ^ mask]) + d[i + 1:])
        tampered += [d[:-1], d + b"\0"]                    # truncated tag, extended
    for k in range(0, len(tampered), 200):                 # paced: a test of checks, not of buffers
        for d in tampered[k:k + 200]:
            p.relay.inject_up(d)
        assert wait_until(lambda k=k: p.edge.stats.total_drops() == min(k + 200, len(tampered)), 10.0)
    assert p.got_edge.items == [] and p.edge.stats.total_drops() == len(tampered)
    assert p.edge.stats.drops["auth"] > 0
    for d in originals:                                    # the untouched datagrams still pass
        p.relay.inject_up(d)
    assert p.got_edge.wait_for(1) and len(p.got_edge.items) == 1


def forged_datagrams(n, session, rng):
    """Datagrams an attacker without the key can make: random bytes, valid-looking headers
    (with the live session id and random ones), truncations, oversized ones."""
    out = []
    for i in range(n):
        kind = i % 5
        if kind == 0:
            out.append(os.urandom(rng.randint(0, 300)))
            continue
        sid = session if kind in (1, 2) else rng.getrandbits(64)
        topic = rng.choice([ODOM, OBST, CMD_OLD, 0, 99])
        flags = wire.FLAG_UP | (wire.FLAG_CONTROL if topic == 0 else 0)
        hdr = wire.pack_header(flags, topic, 0, 1, sid, rng.getrandbits(63) + 1, 0)
        body = os.urandom(rng.choice([16, 41 + 16, 200]))
        out.append(hdr + body if kind != 4 else hdr + os.urandom(1300))
    return out


def kernel_drops(port):
    """Datagrams the kernel dropped for the UDP socket bound to ``port`` (full receive buffer)."""
    for name in ("/proc/net/udp", "/proc/net/udp6"):
        with open(name) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if int(cols[1].rsplit(":", 1)[1], 16) == port:
                    return int(cols[-1])
    raise LookupError(port)


def test_a_flood_of_forged_packets_leaves_legitimate_traffic_flowing(make_pair):
    p = make_pair()
    rng = random.Random(11)
    forged = forged_datagrams(20000, p.onboard._tx_session, rng)
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent_legit = []
    flood_over = threading.Event()

    def legit():                                   # 500 Hz, during the burst and 50 more after it
        i = after = 0
        while after < 50:
            payload = b"legit-%d" % i
            if p.onboard.send(ODOM if i % 2 else CMD_OLD, payload):
                sent_legit.append(payload)
            i += 1
            after += flood_over.is_set()
            time.sleep(0.002)

    k0 = kernel_drops(p.edge.address[1])
    t = threading.Thread(target=legit)
    t.start()
    try:
        t0 = time.monotonic()
        for d in forged:
            attacker.sendto(d, p.edge.address)
        # every forged datagram is either counted by the endpoint or was dropped by the kernel
        # (receive buffer full: the burst outruns Python); the endpoint keeps up and recovers
        assert wait_until(lambda: p.edge.stats.total_drops() + kernel_drops(p.edge.address[1]) - k0 >= 20000, 20.0)
        t_flood = time.monotonic() - t0
        flood_over.set()
    finally:
        flood_over.set()
        t.join()
        attacker.close()
    lost = lambda: kernel_drops(p.edge.address[1]) - k0  # noqa: E731

    def unaccounted():   # datagrams sent to the edge that are neither delivered, dropped nor lost
        e = p.edge.stats
        return (20000 + len(sent_legit) + p.onboard.stats.control_sent
                - (len(p.got_edge.items) + e.total_drops() + lost() + e.control_received))

    assert wait_until(lambda: unaccounted() == 0, 5.0)
    got = p.got_edge.payloads()
    assert set(got) <= set(sent_legit)                          # nothing forged was delivered
    assert sent_legit[-50:] == got[-50:]                        # traffic after the flood flows, all of it
    assert p.edge.stats.total_drops() <= 20000                  # no legitimate datagram was refused
    assert p.edge.peer_addr == p.relay.address                  # the attacker did not steal the peer address
    print("flood: %d forged in %.2f s; kernel dropped %d; legit delivered %d/%d"
          % (len(forged), t_flood, lost(), len(got), len(sent_legit)))


def test_peer_restart_gets_a_new_session_and_the_old_ones_datagrams_are_refused(make_pair, key):
    p = make_pair()
    p.onboard.send(ODOM, b"before restart")
    assert p.got_edge.wait_for(1)
    old_sid = p.edge.sessions.current.sid
    old = list(p.relay.up)
    p.onboard.close()
    ocfg = make_config("onboard", peer="127.0.0.1:%d" % p.relay.address[1], listen="127.0.0.1:0")
    got_o = Collector()
    p.onboard = Endpoint(ocfg, key, handler=got_o).start()
    assert wait_until(lambda: p.edge.sessions.current.sid != old_sid and p.onboard.sessions.current is not None)
    p.onboard.send(ODOM, b"after restart")
    assert p.got_edge.wait_for(2)
    for d in old:
        p.relay.inject_up(d)
    # its data: a retired session, before any cryptography; its control records (the instance is
    # never retired, review H2): each one seen already, refused by the instance's window
    n_control = sum(1 for d in old if wire.unpack_header(d).flags & wire.FLAG_CONTROL)
    assert 0 < n_control < len(old)
    assert wait_until(lambda: drops(p.edge, "old_session") == len(old) - n_control
                      and drops(p.edge, "replay") == n_control)
    assert p.got_edge.payloads() == [b"before restart", b"after restart"]


def test_recorded_traffic_replayed_to_a_restarted_edge_delivers_nothing(make_pair, key):
    p = make_pair()
    for i in range(5):
        p.onboard.send(ODOM, b"m%d" % i)
    assert p.got_edge.wait_for(5)
    recording = list(p.relay.up)
    fresh_got = Collector()
    fresh = Endpoint(make_config("edge", listen="127.0.0.1:0"), key, handler=fresh_got).start()
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind(("127.0.0.1", 0))
    try:
        for d in recording:
            attacker.sendto(d, fresh.address)
        assert wait_until(lambda: drops(fresh, "unknown_session") >= 5)   # no key of that pairing here: no cryptography
        assert fresh_got.items == [] and fresh.sessions.current is None and fresh.peer_addr is None
        # it challenged the sender; the recording cannot answer, so nothing changes
        attacker.settimeout(1.0)
        assert wire.unpack_header(attacker.recvfrom(2048)[0]).flags & wire.FLAG_CONTROL
    finally:
        attacker.close()
        fresh.close()


def test_edge_restart_is_picked_up_by_the_onboard_endpoint(make_pair, key):
    p = make_pair()
    old_sid = p.onboard.sessions.current.sid
    port = p.edge.address[1]
    p.edge.close()
    got_e = Collector()
    p.edge = Endpoint(make_config("edge", listen="127.0.0.1:%d" % port), key, handler=got_e).start()
    assert wait_until(lambda: p.edge.sessions.current is not None
                      and p.onboard.sessions.current.sid != old_sid, 5.0)
    p.onboard.send(ODOM, b"after edge restart")
    p.edge.send(CMD, b"cmd after edge restart")
    assert got_e.wait_for(1) and p.got_onboard.wait_for(1)


@pytest.mark.parametrize("variant", ["wrong_key", "insecure_onboard", "config_mismatch"])
def test_a_misconfigured_peer_is_refused(make_pair, variant):
    over, kw = {}, {}
    if variant == "wrong_key":
        kw["onboard_key"] = keyfile.generate_key()
    elif variant == "insecure_onboard":
        over["insecure"] = True
    else:
        from tunnel_testlib import load_params
        topics = load_params("onboard")["topics"]
        topics[1] = dict(topics[1], type="nav_msgs/Path")
        over["topics"] = topics
    p = make_pair(onboard=over, handshake=False, **kw)
    reason = {"wrong_key": "auth", "insecure_onboard": "insecure_mismatch", "config_mismatch": "config_mismatch"}
    assert wait_until(lambda: drops(p.edge, reason[variant]) >= 2, 5.0)
    p.onboard.send(ODOM, b"x")
    assert p.edge.sessions.current is None and p.got_edge.items == []


def test_both_insecure_works_and_is_marked_on_the_wire(make_pair):
    p = make_pair(edge={"insecure": True}, onboard={"insecure": True})
    p.onboard.send(ODOM, b"plain")
    assert p.got_edge.wait_for(1)
    d = data_datagrams(p.relay.up, ODOM)[0]
    assert header_of(d).flags & wire.FLAG_INSECURE and d.endswith(b"plain")


def test_reflected_and_malformed_datagrams_are_dropped_by_reason(make_pair):
    p = make_pair()
    p.edge.send(CMD, b"down")
    assert p.got_onboard.wait_for(1)
    down = [d for d in p.relay.down if header_of(d).topic_id == CMD][0]
    up = p.relay.up[0]
    p.relay.inject_up(down)                                   # the edge's own datagram back at it
    p.relay.inject_up(b"\0" * 2000)                           # oversized
    p.relay.inject_up(b"P5\x01")                              # truncated header
    p.relay.inject_up(up[:wire.HEADER_LEN + 3])               # too short to hold a tag
    with p.onboard._tx_lock:                                  # authentic, but topic 77 / an edge 'out' id
        p.onboard._send_locked(77, [b"x"], p.onboard.peer_addr, None)
        p.onboard._send_locked(CMD, [b"x"], p.onboard.peer_addr, None)
    assert wait_until(lambda: (drops(p.edge, "wrong_direction"), drops(p.edge, "oversized"),
                               drops(p.edge, "truncated"), drops(p.edge, "unknown_topic")) == (1, 1, 2, 2))
    assert p.got_edge.items == []


def test_rate_limit_handler_and_decode_errors_are_counted_not_fatal(make_pair):
    from tunnel_testlib import load_params
    topics = [dict(t, rate_limit=5.0) if t["id"] == OBST else t for t in load_params("onboard")["topics"]]
    p = make_pair(onboard={"topics": topics})
    sent = sum(p.onboard.send(OBST, b"o") for _ in range(50))
    assert sent <= 3 and drops(p.onboard, "rate_limit", OBST) == 50 - sent

    class Bad:
        def decode(self, payload):
            if payload == b"undecodable":
                raise ValueError("bad")
            return payload

    calls = []

    def handler(topic, obj, payload, d):
        if topic.id != ODOM:
            return
        calls.append(payload)
        if payload == b"boom":
            raise RuntimeError("handler bug")

    p.edge.codecs[ODOM] = Bad()
    p.edge.handler = handler
    for m in (b"undecodable", b"boom", b"fine"):
        p.onboard.send(ODOM, m)
    assert wait_until(lambda: b"fine" in calls)
    assert calls == [b"boom", b"fine"]
    assert drops(p.edge, "decode", ODOM) == 1 and drops(p.edge, "handler_error", ODOM) == 1


def test_edge_follows_the_peer_to_a_new_address(make_pair):
    p = make_pair(relay=False)
    p.onboard.send(ODOM, b"a")
    assert p.got_edge.wait_for(1)
    first = p.edge.peer_addr
    p.onboard.rebind()
    p.onboard.send(ODOM, b"b")
    assert p.got_edge.wait_for(2)
    assert p.edge.peer_addr != first and p.edge.peer_addr[1] == p.onboard.address[1]
    p.edge.send(CMD, b"reaches the new port")
    assert p.got_onboard.wait_for(1)


def test_onboard_moves_to_a_new_source_port_when_unanswered(make_pair):
    p = make_pair(onboard={"rebind_after": 0.3, "keepalive_period": 0.1})
    port0 = p.onboard.address[1]
    p.relay.hold_down = True                       # the path back is blackholed
    assert wait_until(lambda: p.onboard.stats.rebinds >= 1, 3.0)
    assert p.onboard.address[1] != port0
    p.relay.hold_down = False
    seen = p.onboard.peer_last_seen
    assert wait_until(lambda: p.onboard.peer_last_seen != seen, 3.0)
    p.edge.send(CMD, b"back")
    assert p.got_onboard.wait_for(1)


def test_keepalives_measure_the_round_trip(make_pair):
    p = make_pair(onboard={"keepalive_period": 0.05})
    assert wait_until(lambda: p.onboard.stats.rtt >= 0.0, 3.0)
    assert p.onboard.stats.rtt < 0.5
    snap = p.edge.snapshot()
    assert snap["peer"] == "127.0.0.1:%d" % p.relay.address[1] and 0.0 <= snap["peer_last_seen"] < 1.0


def test_ipv6_loopback(key):
    if not socket.has_ipv6:
        pytest.skip("no IPv6")
    got = Collector()
    try:
        edge = Endpoint(make_config("edge", listen="[::1]:0"), key, handler=got).start()
    except OSError:
        pytest.skip("no IPv6 loopback here")
    onboard = Endpoint(make_config("onboard", peer="[::1]:%d" % edge.address[1]), key).start()
    try:
        assert wait_until(lambda: edge.sessions.current is not None and onboard.sessions.current is not None)
        onboard.send(ODOM, b"over v6")
        assert got.wait_for(1) and edge.snapshot()["peer"] == "[::1]:%d" % onboard.address[1]
    finally:
        onboard.close()
        edge.close()
