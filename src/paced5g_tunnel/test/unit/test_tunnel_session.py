"""The handshake's bookkeeping without sockets: nonces, pairing, agreement on keys, bounds."""
from paced5g_tunnel import wire
from paced5g_tunnel.crypto import Keyring
from paced5g_tunnel.replay import ReplayWindow
from paced5g_tunnel.session import Handshake, random_u64

KEY = Keyring(b"k" * 32)


def control(challenge=0, echo=0, paired=0):
    return wire.Control(False, 0, challenge, echo, 0, paired)


def pair_up(onboard, edge, now=0.0):
    """The three records of a handshake, straight from one Handshake to the other."""
    c_o, _, _ = onboard.outgoing(now)
    c_e, echo = edge.respond(onboard.instance, c_o, now)
    assert echo == c_o and onboard.challenge_valid(c_o, now)
    onboard.pair(edge.instance, c_o, c_e, now)
    _, echo, paired = onboard.outgoing(now)
    assert (echo, paired) == (c_e, c_o)
    assert edge.confirms(onboard.instance, echo, paired, now)
    edge.pair(onboard.instance, echo, paired, now)


def test_challenges_are_reused_briefly_then_fresh_expire_and_die_with_a_pairing():
    hs = Handshake(KEY, "onboard", 1, challenge_ttl=5.0, challenge_refresh=0.2)
    c1 = hs.issue_challenge(0.0)
    assert c1 != 0 and hs.issue_challenge(0.1) == c1
    c2 = hs.issue_challenge(0.3)
    assert c2 != c1
    assert hs.challenge_valid(c1, 4.9) and not hs.challenge_valid(c1, 5.1)
    assert not hs.challenge_valid(0, 0.0) and not hs.challenge_valid(c1 ^ 1, 1.0)
    hs.pair(7, c2, 99, 1.0)
    assert not hs.challenge_valid(c2, 1.0)      # a response echoing it can never pair again


def test_both_ends_derive_the_same_traffic_sessions_and_every_input_counts():
    o, e = Handshake(KEY, "onboard", 11), Handshake(KEY, "edge", 22)
    pair_up(o, e)
    po, pe = o.current, e.current
    assert (po.tx_sid, po.rx_sid) == (pe.rx_sid, pe.tx_sid) and po.tx_sid != po.rx_sid
    hdr = b"h" * 34
    assert pe.rx_cipher.open(1, hdr, po.tx_cipher.seal(1, hdr, b"up")) == b"up"
    assert po.rx_cipher.open(1, hdr, pe.tx_cipher.seal(1, hdr, b"down")) == b"down"
    assert e.in_pairing(11, control(0, pe.ours, pe.theirs)) and not e.in_pairing(12, control(0, pe.ours, pe.theirs))
    # the same two instances paired again (new challenges): new sessions, the old ones retired
    old = po.rx_sid
    pair_up(o, e, 1.0)
    assert o.current.rx_sid != old and o.is_retired(old) and not o.is_retired(22)


def test_the_edge_confirms_only_what_it_responded_to_in_time():
    e = Handshake(KEY, "edge", 22, challenge_ttl=5.0)
    c_e, _ = e.respond(11, 555, 0.0)
    # one pending response per instance: a later request (a new challenge) gets the same pair
    # again while it is younger than challenge_ttl / 2, so a confirmation in flight still matches
    assert e.respond(11, 555, 1.0) == e.respond(11, 556, 2.5) == (c_e, 555)
    assert not e.confirms(12, c_e, 555, 1.0)                 # another instance
    assert not e.confirms(11, c_e, 554, 1.0)                 # another onboard challenge
    assert not e.confirms(11, c_e, 555, 5.1)                 # too late
    assert e.confirms(11, c_e, 555, 4.9)
    e.expire(6.0)
    assert not e.confirms(11, c_e, 555, 4.9)


def test_a_new_pairing_retires_the_old_traffic_session_but_not_the_instance_or_its_window():
    """Review H2: the old peer may be a live process (a second edge holding the key): retiring
    its instance locked it out for good. Its session is retired; its records' window is kept."""
    o = Handshake(KEY, "onboard", 11)
    o.remember(21).update(5)
    first = o.pair(21, 1, 2, 0.0)[0]
    o.pair(22, 3, 4, 1.0)
    assert o.is_retired(first.rx_sid) and o.current.peer == 22
    assert not o.is_retired(21) and not o.window(21).check(5) and o.window(21).check(6)


def test_one_pending_response_per_instance_renewed_after_half_the_ttl():
    """Review M2: a recording of one instance's many requests holds one entry, not one each."""
    e = Handshake(KEY, "edge", 22, challenge_ttl=5.0, max_pending=4)
    firsts = [e.respond(7, c, 0.1 * c)[0] for c in range(1, 21)]      # 20 requests in 2 s
    assert len(set(firsts)) == 1 and len(e._pending) == 1
    renewed, echo = e.respond(7, 99, 2.7)                           # 2.6 s after the first: renewed
    assert renewed != firsts[0] and echo == 99 and e.confirms(7, renewed, 99, 2.8)
    assert not e.confirms(7, firsts[0], 1, 2.8)                     # the replaced one is gone
    for inst in range(100, 104):                                     # the table is an LRU of instances
        e.respond(inst, 1, 3.0)
    assert len(e._pending) == 4 and not e.confirms(7, renewed, 99, 3.0)


def test_replay_state_outlives_many_other_instances_but_is_bounded():
    e = Handshake(KEY, "edge", 1, max_instances=100)
    e.remember(5).update(3)
    for inst in range(1000, 1099):                           # 99 others: 5 is still remembered
        e.remember(inst).update(1)
    assert not e.window(5).check(3)
    for inst in range(2000, 2101):
        e.remember(inst)
    assert e.window(1000) is None and len(e._windows) == 100


def test_seal_through_refuses_everything_up_to_the_confirming_seq():
    w = ReplayWindow(64)
    w.update(10)
    w.seal_through(40)
    assert [w.check(s) for s in (10, 20, 40, 41)] == [False, False, False, True]
    w.update(50)
    w.seal_through(45)                                       # below the top: 45 and older refused
    assert [w.check(s) for s in (44, 45, 46, 49)] == [False, False, True, True]


def test_random_u64_is_never_zero():
    zeros = iter([b"\0" * 8, b"\0" * 8, b"\0" * 7 + b"\1"])
    assert random_u64(lambda n: next(zeros)) == 1
