"""Anti-replay window: each seq once, reordering within the window, nothing too old."""
import random

import pytest

from paced5g_tunnel.replay import ReplayWindow


def accept(w, seq):
    ok = w.check(seq)
    if ok:
        w.update(seq)
    return ok


def test_window_must_be_at_least_64():
    with pytest.raises(ValueError):
        ReplayWindow(32)
    assert ReplayWindow(64).size == 64


def test_each_sequence_number_once_and_zero_never():
    w = ReplayWindow(64)
    assert not w.check(0)
    assert [accept(w, s) for s in (1, 2, 3)] == [True] * 3
    assert [accept(w, s) for s in (1, 2, 3)] == [False] * 3


def test_reordered_within_window_accepted_older_refused():
    w = ReplayWindow(64)
    assert accept(w, 100)
    assert accept(w, 37)          # 100 - 37 = 63 < 64
    assert not accept(w, 36)      # 64 behind: outside the window
    assert accept(w, 99) and not accept(w, 99)
    assert accept(w, 100 + 1000)  # big jump clears the mask
    assert accept(w, 1100 - 63) and not accept(w, 100)


def test_random_order_matches_a_set_model():
    rng = random.Random(4)
    w = ReplayWindow(128)
    seen = set()
    top = 0
    for _ in range(20000):
        s = max(1, top + rng.randint(-200, 5))
        expect = s not in seen and (s > top or top - s < 128)
        assert accept(w, s) == expect
        if expect:
            seen.add(s)
            top = max(top, s)
