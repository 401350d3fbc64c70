"""The garbage collector's counters a node publishes (collections per generation, their time)."""
import gc

from paced5g_control.gc_stats import GcStats


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 0.004                    # every reading 4 ms later: a collection lasts 4 ms
        return self.t


def test_collections_are_counted_per_generation_and_timed():
    stats = GcStats(clock=Clock()).install()
    try:
        before = stats.values()
        gc.collect(0)
        gc.collect(2)
        gc.collect(2)
        v = stats.values()
    finally:
        stats.remove()
    assert v["gc_gen0"] - before["gc_gen0"] >= 1 and v["gc_gen2"] - before["gc_gen2"] == 2
    n = sum(v[k] for k in ("gc_gen0", "gc_gen1", "gc_gen2"))
    assert v["gc_time_ms"] == round(4.0 * n, 3) and v["gc_max_ms"] == 4.0
    gc.collect(2)
    assert stats.values() == v, "removed: nothing counted any more"


def test_install_is_idempotent():
    stats = GcStats()
    stats.install()
    stats.install()
    try:
        assert gc.callbacks.count(stats._callback) == 1
    finally:
        stats.remove()
    assert stats._callback not in gc.callbacks
