"""Command freshness onboard: stale bursts refused, order kept, and no lock-out after a clock step
(paced5g_tunnel.freshness, through the arbiter where the failsafe matters)."""
import pytest

from paced5g_tunnel.freshness import OLD_SEQ, STALE, CommandFreshness, FreshnessParams
from paced5g_tunnel.onboard import EDGE, FAILSAFE, CommandArbiter

HOVER = 0.027 * 9.81
TS = 1.0 / 30.0
OFFSET = 1234.5     # onboard clock - edge clock [s]: any value, it is never needed
DELAY = 0.02        # [s] downlink


class Edge:
    """Commands at 30 Hz: (seq, stamp on the edge clock)."""

    def __init__(self):
        self.seq = 0

    def command(self, t_edge):
        self.seq += 1
        return self.seq, t_edge


def deliver(arb, seq, stamp, t_arrival, health=0):
    """One command reaches the drone at ``t_arrival`` (the onboard monotonic and wall clocks agree
    here up to OFFSET)."""
    return arb.on_command(HOVER, 0.0, 0.0, 0.0, t_arrival, health=health, seq=seq, stamp=stamp,
                          onboard_clock=t_arrival + OFFSET)


def steady(arb, edge, t0, t1, delay=DELAY, clock_step=0.0, odom=None):
    """Commands stamped every TS from t0 to t1 arriving ``delay`` later; the arbiter ticked at 50 Hz
    between them. Returns [(arrival time, flown?)]."""
    out, t, next_tick = [], t0, t0
    while t < t1 - 1e-9:
        while next_tick <= t + delay:
            if odom is not None:
                arb.on_odometry(next_tick, odom, (0.0, 0.0, 0.0))
            arb.tick(next_tick)
            next_tick += 0.02
        seq, stamp = edge.command(t + clock_step)
        out.append((t + delay, deliver(arb, seq, stamp, t + delay) is not None))
        t += TS
    return out


def test_a_released_4_s_queue_is_refused_but_for_its_newest_max_age():
    arb, edge = CommandArbiter(10.0, {}), Edge()
    assert all(ok for _, ok in steady(arb, edge, 0.0, 5.0, odom=(0.0, 0.0, 1.0)))
    a_min = arb.freshness.a_min
    assert a_min == pytest.approx(OFFSET + DELAY, abs=1e-9)
    # 4 s stall of the downlink: 120 commands queue up, then arrive 0.1 ms apart, oldest first
    queue = [edge.command(5.0 + k * TS) for k in range(120)]
    for t in (5.1, 5.3, 6.0, 8.0):
        arb.on_odometry(t, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        arb.tick(t)
    assert arb.mode == FAILSAFE
    t_release, flown, modes, ages = 5.0 + 120 * TS + 0.005, [], [], []
    for k, (seq, stamp) in enumerate(queue):
        t = t_release + 0.0001 * k
        flown.append(deliver(arb, seq, stamp, t) is not None)
        modes.append(arb.mode)
        ages.append(t + OFFSET - stamp - a_min)
    assert flown == [age <= 0.3 for age in ages]
    assert flown == [False] * 111 + [True] * 9                     # the last 0.3 s of the queue
    assert modes == [FAILSAFE] * 111 + [EDGE] * 9                  # the stale part never took control
    assert arb.refusals == {STALE: 111} and arb.freshness.resyncs == 0


def test_a_long_silence_keeps_the_reference():
    """Longer than the window: the last minimum stays, so the queue is still refused."""
    fr, edge = CommandFreshness(), Edge()
    for k in range(60):
        seq, stamp = edge.command(k * TS)
        assert fr.check(k * TS + DELAY, k * TS + DELAY + OFFSET, stamp, seq) is None
        fr.flown(seq, stamp)
    t = 60 * TS + 15.0                                            # 15 s later, a 15 s old command
    seq, stamp = edge.command(60 * TS)
    assert fr.check(t, t + OFFSET, stamp, seq) == STALE


def test_a_slowly_rising_delay_is_followed_by_the_window():
    """+0.5 s over 60 s (83 ms per 10 s window): never stale; with no sliding it would be."""
    arb, edge = CommandArbiter(10.0, {}), Edge()
    t, refused = 0.0, 0
    while t < 60.0:
        seq, stamp = edge.command(t)
        refused += deliver(arb, seq, stamp, t + DELAY + 0.5 * t / 60.0) is None
        t += TS
    assert refused == 0
    assert arb.freshness.a_min == pytest.approx(OFFSET + DELAY + 0.5 * 50.0 / 60.0, abs=0.01)   # 10 s ago
    fr = CommandFreshness({"window": 100.0, "resync_after": 100.0})   # no sliding, no resync
    edge, t, refused = Edge(), 0.0, []
    while t < 60.0:
        seq, stamp = edge.command(t)
        if fr.check(t, t + DELAY + 0.5 * t / 60.0 + OFFSET, stamp, seq) is None:
            fr.flown(seq, stamp)
        else:
            refused.append(t)
        t += TS
    assert refused[0] == pytest.approx(36.0, abs=TS) and len(refused) == pytest.approx(24 * 30, abs=1)


def test_a_clock_step_resyncs_after_resync_after_and_then_flies():
    arb, edge = CommandArbiter(10.0, {}), Edge()
    steady(arb, edge, 0.0, 3.0, odom=(0.0, 0.0, 1.0))
    out = steady(arb, edge, 3.0, 6.0, clock_step=-2.0, odom=(0.0, 0.0, 1.0))   # the edge clock steps back 2 s
    first = next(t for t, ok in out if ok)
    assert 3.0 + DELAY + 1.0 <= first <= 3.0 + DELAY + 1.0 + TS + 1e-9
    assert all(ok for t, ok in out if t >= first)
    assert arb.freshness.resyncs == 1
    assert arb.freshness.a_min == pytest.approx(OFFSET + DELAY + 2.0, abs=1e-9)
    assert arb.mode == EDGE and set(arb.refusals) == {STALE} and arb.refusals[STALE] in (30, 31)   # 1 s at 30 Hz


def test_a_queue_draining_faster_than_real_time_is_not_mistaken_for_a_clock_step():
    """A 3 s backlog arriving at twice the command rate: a falls 1 s per second, so no resync;
    only the commands within max_age of a_min fly."""
    arb, edge = CommandArbiter(10.0, {}), Edge()
    steady(arb, edge, 0.0, 2.0)
    backlog = [edge.command(2.0 + k * TS) for k in range(180)]   # stamped 2..8 s, arriving from 5 s
    flown = []
    for k, (seq, stamp) in enumerate(backlog):
        t = 5.0 + k * TS / 2
        if deliver(arb, seq, stamp, t) is not None:
            flown.append(t + OFFSET - stamp - arb.freshness.a_min)
    assert arb.freshness.resyncs == 0
    assert flown and max(flown) <= 0.3 and len(flown) == 180 - arb.refusals[STALE]


def test_sparse_stale_commands_do_not_resync():
    """Gaps above max_age: not "commands keep arriving"; refused for as long as they come so."""
    fr, edge = CommandFreshness(), Edge()
    seq, stamp = edge.command(0.0)
    fr.check(DELAY, DELAY + OFFSET, stamp, seq)
    for k in range(1, 11):
        seq, stamp = edge.command(k * 0.5 - 1.0)                  # 1 s old, one every 0.5 s
        assert fr.check(k * 0.5 + DELAY, k * 0.5 + DELAY + OFFSET, stamp, seq) == STALE
    assert fr.resyncs == 0


def test_old_seq_is_refused_and_a_restarted_mpc_is_not():
    arb = CommandArbiter(10.0, {})
    assert deliver(arb, 10, 100.0, 100.02) is not None
    assert deliver(arb, 10, 100.0, 100.03) is None and arb.last_refusal == OLD_SEQ   # a duplicate
    assert deliver(arb, 9, 99.99, 100.04) is None and arb.last_refusal == OLD_SEQ    # reordered
    assert deliver(arb, 1, 100.05, 100.07) is not None              # a restarted MPC: seq 1, later stamp
    assert deliver(arb, 11, 100.04, 100.08) is not None             # an edge clock stepped back a bit
    assert arb.refusals == {OLD_SEQ: 2}


def test_only_old_seq_for_resync_after_forgets_the_order_reference():
    fr = CommandFreshness({"enabled": False})
    assert fr.check(0.0, 0.0, 100.0, 1000) is None
    fr.flown(1000, 100.0)
    verdicts = [fr.check(0.1 + k * TS, 0.0, 50.0 + k * TS, 1 + k) for k in range(40)]   # both behind
    n = verdicts.index(None)
    assert verdicts[:n] == [OLD_SEQ] * n and 1.0 <= n * TS <= 1.0 + 2 * TS
    assert fr.seq_resyncs == 1


def test_disabled_freshness_flies_a_stale_queue_in_order():
    arb, edge = CommandArbiter(10.0, {}, {"enabled": False}), Edge()
    steady(arb, edge, 0.0, 1.0)
    queue = [edge.command(1.0 + k * TS) for k in range(60)]
    assert all(deliver(arb, s, st, 4.0 + 0.001 * k) is not None for k, (s, st) in enumerate(queue))


def test_freshness_params_are_validated():
    with pytest.raises(ValueError):
        FreshnessParams.from_dict({"max_age": 0.0})
    with pytest.raises(ValueError):
        FreshnessParams.from_dict({"windwo": 1.0})
    assert FreshnessParams.from_dict({}) == FreshnessParams(enabled=True, window=10.0, max_age=0.3, resync_after=1.0)
