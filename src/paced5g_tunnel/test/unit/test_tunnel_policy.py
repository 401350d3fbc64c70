"""Rate limit and latest-only filter."""
from paced5g_tunnel.policy import LatestOnly, TokenBucket


def test_token_bucket_rate_and_burst():
    b = TokenBucket(10.0, burst=2)
    assert [b.allow(0.0) for _ in range(3)] == [True, True, False]
    passed = sum(b.allow(0.001 * i) for i in range(1, 2001))  # 2 s at 1 kHz offered
    assert 19 <= passed <= 21
    assert all(TokenBucket(0.0).allow(0.0) for _ in range(100))


def test_latest_only_orders_and_resets():
    f = LatestOnly(True)
    assert not f.is_stale(5)
    f.delivered(5)
    assert f.is_stale(5) and f.is_stale(3) and not f.is_stale(6)
    f.reset()
    assert not f.is_stale(1)
    g = LatestOnly(False)
    g.delivered(9)
    assert not g.is_stale(1)
