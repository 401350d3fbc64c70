"""Peer session bookkeeping: challenges, confirmation, retirement, bounds."""
from paced5g_tunnel.crypto import Keyring
from paced5g_tunnel.session import PeerSessions, random_u64


def sessions(**kw):
    return PeerSessions(Keyring(b"k" * 32), "up", **kw)


def test_challenges_are_reused_briefly_then_fresh_and_expire():
    ps = sessions(challenge_ttl=5.0, challenge_refresh=0.2)
    c1 = ps.issue_challenge(0.0)
    assert c1 != 0 and ps.issue_challenge(0.1) == c1
    c2 = ps.issue_challenge(0.3)
    assert c2 != c1
    assert ps.echo_valid(c1, 4.9) and not ps.echo_valid(c1, 5.1)
    assert not ps.echo_valid(0, 0.0) and not ps.echo_valid(c1 ^ 1, 1.0)


def test_confirming_a_new_session_retires_the_old_and_drops_waiting_ones():
    ps = sessions()
    a = ps.candidate(1, 0.0)
    ps.admit(a)
    assert ps.get(1) is a and not a.confirmed and ps.needs_confirmation()
    assert ps.confirm(a) is None and ps.current is a and not ps.needs_confirmation()
    b, c = ps.candidate(2, 1.0), ps.candidate(3, 1.0)
    ps.admit(b)
    ps.admit(c)
    assert ps.confirm(b) is a
    assert ps.is_retired(1) and ps.get(3) is None and ps.get(1) is None and ps.current is b


def test_tables_are_bounded():
    ps = sessions(max_pending=4, max_retired=3)
    for sid in range(1, 20):
        ps.admit(ps.candidate(sid, float(sid)))
    assert [ps.get(s) is not None for s in (15, 16, 17, 18, 19)] == [False, True, True, True, True]
    for sid in range(100, 110):
        ps.confirm(ps.candidate(sid, 0.0))
    assert [ps.is_retired(s) for s in (105, 106, 107, 108, 109)] == [False, True, True, True, False]
    ps.admit(ps.candidate(500, 0.0))
    ps.expire(20.0, ttl=10.0)
    assert ps.get(500) is None and ps.current.sid == 109


def test_random_u64_is_never_zero():
    zeros = iter([b"\0" * 8, b"\0" * 8, b"\0" * 7 + b"\1"])
    assert random_u64(lambda n: next(zeros)) == 1
