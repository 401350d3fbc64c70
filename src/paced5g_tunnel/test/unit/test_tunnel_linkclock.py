"""The edge clock and the round trip from authenticated pings (freshness.LinkClock), in numbers.

Each ping bounds the edge clock's offset to [t2 - t4, t2 - t1] whatever the delays; the clock keeps
the intersection (widened by the drift allowance), and a datagram's worst-case age is measured
against the far end of it (review H1: with the old estimate, held ping answers moved the offset and
commands seconds old flew)."""
import pytest

from paced5g_tunnel.freshness import NO_CLOCK, TOO_OLD, FreshnessParams, LinkClock

OFFSET = 1234.5        # [s] edge wall clock - onboard monotonic clock


def ping(clock, t1, up, down, offset=OFFSET):
    """One ping at t1 with the given one-way delays; returns the RTT the clock measured."""
    stamp = int(round(t1 * 1e9))             # the ping's header time (only a key for the answer)
    clock.ping_sent(stamp, t1)
    return clock.answer(stamp, int(round((t1 + up + offset) * 1e9)), t1 + up + down)


def sent_by_edge(t, offset=OFFSET):
    return int(round((t + offset) * 1e9))


def test_one_ping_bounds_the_offset_and_the_worst_age_is_the_round_trip_whatever_the_split():
    for up, down in [(0.03, 0.03), (0.001, 0.059), (0.059, 0.001)]:
        c = LinkClock()
        assert ping(c, 10.0, up, down) == pytest.approx(0.06)
        assert c.lo == pytest.approx(OFFSET - down) and c.hi == pytest.approx(OFFSET + up)
        # a command sent at 10.1 s that takes the ping's down delay: its true age is `down`, the
        # bound up + down (either split is possible) + the drift allowance (1 ms/s since the ping);
        # 0.2 s later than usual: 0.2 s more
        assert c.worst_age(sent_by_edge(10.1), 10.1 + down) == pytest.approx(0.06, abs=1e-4)
        assert c.worst_age(sent_by_edge(10.1), 10.1 + down + 0.2) == pytest.approx(0.26, abs=3e-4)
        assert c.age(sent_by_edge(10.1), 10.1 + down) == pytest.approx(0.03, abs=1e-4)   # the middle


def test_the_intersection_narrows_to_the_fastest_delays_of_each_direction():
    c = LinkClock()
    for k, (up, down) in enumerate([(0.05, 0.02), (0.02, 0.05), (0.04, 0.04), (0.03, 0.06)]):
        ping(c, 10.0 + 0.5 * k, up, down)
    # [offset - fastest down, offset + fastest up], less than 2 ms of drift allowance wider
    assert c.lo == pytest.approx(OFFSET - 0.02, abs=0.002) and c.hi == pytest.approx(OFFSET + 0.02, abs=0.002)
    assert c.half_width < 0.0215 and c.rtt == pytest.approx(0.09)


def test_the_limit_is_rtt_plus_margin_capped_by_max_transit():
    c = LinkClock(FreshnessParams(transit_margin=0.1))
    assert c.verdict(sent_by_edge(0.0), 0.0) == NO_CLOCK          # nothing known before a ping
    ping(c, 10.0, 0.03, 0.03)
    # a command that takes d has the worst-case age d + 0.03 (the fastest up delay) + drift
    assert c.verdict(sent_by_edge(10.1), 10.1 + 0.129) is None     # 0.1592 <= 0.06 + 0.1
    assert c.verdict(sent_by_edge(10.1), 10.1 + 0.131) == TOO_OLD  # 0.1612
    for k in range(3):                                             # the link slows to 1.2 s round trips
        ping(c, 11.0 + k, 0.6, 0.6)
    assert c.rtt == pytest.approx(1.2) and c.limit() == 0.5        # the cap (default max_transit 0.5 s)
    assert c.hi == pytest.approx(OFFSET + 0.03 + 0.004, abs=0.001)  # slow pings contain it: drift only
    assert c.verdict(sent_by_edge(14.0), 14.0 + 0.46) is None      # worst age 0.46 + 0.03 + 4.4 ms of drift
    assert c.verdict(sent_by_edge(14.0), 14.0 + 0.48) == TOO_OLD


def test_held_ping_answers_do_not_move_the_offset_so_held_commands_are_refused():
    """Review H1's attack on the clock alone: after one fast ping, every answer is held 6 s and the
    commands 3 s. The old clock took the offset from the fastest of the last 16 pings; once the
    fast one left, the offset moved by -3 s and 3 s old commands passed."""
    c = LinkClock()
    ping(c, 10.0, 0.03, 0.03)
    lo, hi = c.lo, c.hi
    for k in range(40):                                            # 20 s of held answers
        ping(c, 11.0 + 0.5 * k, 0.03, 6.0)
    g = 1e-3 * (11.0 + 0.5 * 39 + 6.03 - 10.06)                     # the drift allowance since
    assert c.lo == pytest.approx(lo - g, abs=1e-6)                  # widened by the drift only, and
    assert c.hi == pytest.approx(hi, abs=1e-6)                      # not at all where a ping was fast
    assert c.steps == 0 and c.limit() == 0.5
    now = 40.0
    assert c.verdict(sent_by_edge(now - 3.0), now) == TOO_OLD      # held 3 s: refused
    assert c.verdict(sent_by_edge(now - 0.51), now) == TOO_OLD     # anything past the cap
    assert c.verdict(sent_by_edge(now - 0.4), now) is None         # what the cap lets through
    assert c.worst_age(sent_by_edge(now - 0.4), now) - 0.4 < 0.03 + 0.03 + 1e-6   # + hi - true offset


def test_without_pings_the_allowance_grows_with_the_drift():
    c = LinkClock()
    ping(c, 10.0, 0.02, 0.02)
    t = sent_by_edge(100.0)
    assert c.worst_age(t, 100.03) == pytest.approx(0.03 + 0.02 + 1e-3 * 90.0, abs=1e-4)
    assert c.verdict(t, 100.03) is None
    assert c.verdict(sent_by_edge(200.0), 200.03) == TOO_OLD       # 0.05 + 0.19 > 0.04 + 0.15


def test_a_delay_step_is_absorbed_before_the_next_ping():
    """The fault bench's step: +130 ms each way on a 31 ms link, pings every 0.5 s. Until a ping
    shows it, the limit is the old RTT + margin (0.062 + 0.15 s); a command's worst-case age is its
    delay (0.031 + 0.130 s, + 15 ms of jitter) + the fastest up delay (0.031 s)."""
    c = LinkClock()
    for k in range(20):
        ping(c, 10.0 + 0.5 * k, 0.031, 0.031)
    now = 19.6 + 0.031 + 0.130 + 0.015
    assert c.worst_age(sent_by_edge(19.6), now) == pytest.approx(0.207, abs=0.001)
    assert c.verdict(sent_by_edge(19.6), now) is None
    ping(c, 20.0, 0.161, 0.161)
    assert c.verdict(sent_by_edge(20.5), 20.5 + 0.161 + 0.1) is None


@pytest.mark.parametrize("step", [-2.0, -0.2, 2.0])
def test_a_clock_step_is_followed_after_one_ping(step):
    c = LinkClock()
    for k in range(10):
        ping(c, 10.0 + 0.5 * k, 0.02, 0.02)
    assert c.verdict(sent_by_edge(15.0, OFFSET + step), 15.02) == (TOO_OLD if step < 0 else None)
    ping(c, 15.0, 0.02, 0.03, offset=OFFSET + step)                # the edge clock stepped
    assert c.steps == 1
    assert c.lo == pytest.approx(OFFSET + step - 0.03) and c.hi == pytest.approx(OFFSET + step + 0.02)
    assert c.verdict(sent_by_edge(15.1, OFFSET + step), 15.13) is None
    assert c.verdict(sent_by_edge(15.1, OFFSET + step), 15.1 + 0.21) == TOO_OLD


def test_only_our_own_pings_answered_once_count_and_reset_forgets():
    c = LinkClock()
    assert c.answer(123, 456, 1.0) is None                         # never sent
    c.ping_sent(1000, 5.0)
    assert c.answer(1000, int((5.01 + OFFSET) * 1e9), 5.02) == pytest.approx(0.02)
    assert c.answer(1000, int((5.01 + OFFSET) * 1e9), 9.0) is None  # answered already (a replay)
    c.reset()
    assert c.theta is None and c.verdict(sent_by_edge(6.0), 6.0) == NO_CLOCK


def test_bad_parameters_are_refused():
    for bad in ({"transit_margin": 0.0}, {"max_transit": -1.0}, {"clock_drift": 1e-4}, {"clock_drift": 0.5}):
        with pytest.raises(ValueError):
            FreshnessParams.from_dict(bad)
