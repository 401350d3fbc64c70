import numpy as np
import pytest

from paced5g_control.command_history import CommandHistory

TS = 0.04  # command period [s] (binary-friendly so the sums below are exact enough)


def _u(seq):
    return np.array([0.26 + 0.001 * seq, 0.01 * seq, -0.01 * seq])


def _history(n=6, maxlen=256):
    h = CommandHistory(maxlen)
    for s in range(1, n + 1):
        assert h.record_command(s, 10.0 + (s - 1) * TS, _u(s), TS) == "ok"
    return h


def test_applied_seq_is_the_newest_loopback_before_the_odometry():
    h = _history()
    assert h.applied_seq() is None
    for s, t in ((1, 10.10), (2, 10.14), (3, 10.18)):
        assert h.record_loopback(s, t) == "ok"
    assert h.applied_seq() == 3
    assert h.applied_seq(at=10.15) == 2
    assert h.applied_seq(at=10.05) is None
    assert h.loopback_arrival(2) == 10.14 and h.loopback_arrival(5) is None


def test_inputs_since_spans_stamps_skips_elapsed_and_covers_horizon():
    h = _history()
    cmds = h.commands_since(3, horizon=0.1, elapsed=0.01)
    assert [c.seq for c in cmds] == [3, 4, 5]
    np.testing.assert_allclose([c.duration for c in cmds], [TS - 0.01, TS, TS])
    inputs = h.inputs_since(3, horizon=0.1, elapsed=0.01)
    np.testing.assert_array_equal(inputs[1][0], _u(4))
    # the newest command gets its own duration; the predictor extends it beyond
    assert [c.seq for c in h.commands_since(5, horizon=1.0)] == [5, 6]
    assert h.commands_since(5, horizon=1.0)[-1].duration == TS


def test_lost_loopback_is_bridged_by_the_elapsed_time():
    h = _history()
    h.record_loopback(3, 10.18)
    # loop-back of 4 lost: the odometry came 0.05 s after 3's loop-back, 4 has been on for 0.01 s
    cmds = h.commands_since(h.applied_seq(), horizon=0.1, elapsed=0.05)
    assert cmds[0].seq == 4 and cmds[0].duration == pytest.approx(TS - 0.01)
    # past every known command: the newest one remains (the predictor extends it)
    cmds = h.commands_since(3, horizon=0.1, elapsed=5.0)
    assert [c.seq for c in cmds] == [6] and cmds[0].duration == 0.0


def test_reordered_duplicate_and_unknown_loopbacks():
    h = _history()
    assert h.record_loopback(3, 10.18) == "ok"
    assert h.record_loopback(2, 10.19) == "reordered"
    assert h.applied_seq() == 3  # not fooled by the late old one
    assert h.record_loopback(3, 10.20) == "duplicate"
    assert h.record_loopback(99, 10.21) == "unknown"
    c = h.counters
    assert (c["loopbacks"], c["reordered_loopback"], c["duplicate_loopback"], c["unknown_loopback"]) == (2, 1, 1, 1)


def test_restart_late_duplicate_and_invalid_commands():
    h = _history()
    assert h.record_command(3, 10.08, _u(3), TS) == "duplicate"
    assert h.record_command(7, 10.24, [np.nan, 0, 0], TS) == "invalid"
    assert h.record_command(8, 10.28, _u(8), -1.0) == "invalid"
    # seq 1 again with a later stamp: the MPC restarted, the old run is forgotten
    h.record_loopback(2, 10.2)
    assert h.record_command(1, 20.0, _u(1), TS) == "restart"
    assert len(h) == 1 and h.applied_seq() is None and h.newest.stamp == 20.0
    h.record_command(5, 20.16, _u(5), TS)
    # an older command learnt late (e.g. from its loop-back) is put in its place
    assert h.record_command(3, 20.08, _u(3), TS) == "late"
    assert [c.seq for c in h.commands_since(1, 1.0)] == [1, 3, 5]
    # commands that contradict the seq/stamp order (the old run's, arriving late) are dropped
    assert h.record_command(9, 10.3, _u(9), TS) == "stale"
    assert h.record_command(4, 20.05, _u(4), TS) == "stale"  # before its predecessor 3
    assert h.record_command(3, 20.0999, _u(3), TS) == "stale"
    assert [c.seq for c in h.commands_since(1, 1.0)] == [1, 3, 5]
    c = h.counters
    assert (c["restarts"], c["invalid_command"], c["stale_command"], c["late_command"]) == (1, 2, 3, 1)


def test_loopback_of_another_run_is_a_mismatch():
    h = _history()
    assert h.record_loopback(2, 10.2, stamp=9.0) == "mismatch"
    assert h.applied_seq() is None
    assert h.record_loopback(2, 10.2, stamp=10.0 + TS) == "ok" and h.applied_seq() == 2


def test_memory_is_bounded():
    h = CommandHistory(maxlen=10)
    for s in range(1, 101):
        h.record_command(s, s * TS, _u(s), TS)
        h.record_loopback(s, s * TS + 0.07)
    assert len(h) == 10 and h.counters["evicted"] == 90
    assert len(h._arrivals) == 10 and len(h._looped) <= 10
    assert [c.seq for c in h.commands_since(1, 10.0)] == list(range(91, 101))


def test_empty_history_gives_no_inputs():
    assert CommandHistory().inputs_since(1, 0.1) == []
    with pytest.raises(ValueError):
        CommandHistory(maxlen=1)
