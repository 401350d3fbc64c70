"""The mpc's bounded optimizer call: late answers make it busy and come back tagged, a hung call is
abandoned, never a block."""
import threading

import pytest

from paced5g_control.bounded_call import BoundedCall

LONG = 30.0          # a bound that is never reached when the code is right (a failing test ends, not hangs)


class Peer:
    """fn for BoundedCall: answers at once, or blocks until released (a late or a hung optimizer)."""

    def __init__(self):
        self.calls, self.threads = [], []
        self.block = set()             # args that block until release
        self.started = threading.Event()
        self.release = threading.Event()

    def __call__(self, arg):
        self.calls.append(arg)
        self.threads.append(threading.get_ident())
        if arg in self.block:
            self.started.set()
            assert self.release.wait(LONG)
        if arg == "raise":
            raise RuntimeError("connection reset")
        if arg == "raise_timeout":
            raise TimeoutError("socket timeout")
        return "answer %s" % arg


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_an_answer_in_time_is_returned():
    peer = Peer()
    call = BoundedCall(peer, 0.5)
    out = call.call(1, LONG)
    assert out == ("ok", "answer 1", False, None) and call.pending is None
    call.close()


def test_a_late_answer_makes_the_next_steps_busy_then_comes_back_with_its_tag():
    peer, clock = Peer(), Clock()
    call = BoundedCall(peer, 0.5, clock=clock)
    peer.block.add("slow")
    assert call.call("slow", 0.005, tag=(7, 1.25)).status == "timeout"
    clock.t = 0.4                                       # still within abandon_after
    assert call.collect() is None, "still running: nothing to collect, and no wait for it"
    assert call.call(2, LONG) == ("busy", None, False, None)
    assert peer.calls == ["slow"], "nothing goes on the wire while a call is outstanding"
    peer.release.set()
    call.pending.future.result(LONG)                    # the late answer is in
    assert call.collect() == ((7, 1.25), "ok", "answer slow")
    assert call.pending is None and call.collect() is None, "handed back once"
    out = call.call(3, LONG)
    assert out == ("ok", "answer 3", False, None) and peer.calls == ["slow", 3] and call.abandoned == 0
    call.close()


def test_a_late_answer_not_collected_comes_with_the_next_call():
    peer = Peer()
    call = BoundedCall(peer, 0.5)
    peer.block.add("slow")
    assert call.call("slow", 0.005, tag="step 1").status == "timeout"
    peer.release.set()
    call.pending.future.result(LONG)
    out = call.call(4, LONG, tag="step 3")
    assert out.status == "ok" and out.value == "answer 4" and out.late == ("step 1", "ok", "answer slow")
    call.close()


def test_a_late_call_that_failed_comes_back_as_an_error():
    peer = Peer()
    call = BoundedCall(peer, 0.5)
    peer.block.add("raise")
    assert call.call("raise", 0.005, tag=1).status == "timeout"
    peer.release.set()
    with pytest.raises(RuntimeError):
        call.pending.future.result(LONG)
    late = call.collect()
    assert late.tag == 1 and late.status == "error" and isinstance(late.value, RuntimeError)
    call.close()


def test_each_worker_thread_runs_the_start_hook_first():
    peer, clock = Peer(), Clock()
    started = []
    call = BoundedCall(peer, 0.5, clock=clock, on_worker_start=lambda: started.append(threading.get_ident()))
    assert call.call(1, LONG).status == "ok" and call.call(2, LONG).status == "ok"
    assert started == [peer.threads[0]] == [peer.threads[1]], "one worker, hooked once"
    peer.block.add("hang")
    assert call.call("hang", 0.005).status == "timeout"
    clock.t = 0.6
    assert call.call(3, LONG).abandoned                 # a fresh worker: hooked too
    assert started == [peer.threads[0], peer.threads[-1]] and peer.threads[-1] != peer.threads[0]
    peer.release.set()
    call.close()


def test_a_failing_start_hook_costs_nothing():
    peer = Peer()
    call = BoundedCall(peer, 0.5, on_worker_start=lambda: 1 / 0)
    assert call.call(1, LONG) == ("ok", "answer 1", False, None)
    call.close()


def test_a_hung_call_is_abandoned_and_the_next_call_goes_to_a_fresh_worker_at_once():
    peer, clock = Peer(), Clock()
    dropped = []
    call = BoundedCall(peer, 0.5, on_abandon=lambda: dropped.append(clock.t), clock=clock)
    assert call.call(1, LONG).status == "ok"
    peer.block.add("hang")
    assert call.call("hang", 0.005).status == "timeout"
    assert peer.started.wait(LONG)
    for t in (0.1, 0.3, 0.5):                           # busy up to abandon_after ...
        clock.t = t
        assert call.call("x", LONG).status == "busy"
    clock.t = 0.51                                      # ... then abandoned, and this step calls anew
    out = call.call(4, LONG)
    assert out == ("ok", "answer 4", True, None) and dropped == [0.51] and call.abandoned == 1
    assert peer.threads[-1] != peer.threads[0], "the stuck worker runs nothing more"
    clock.t = 0.6
    assert call.call(5, LONG) == ("ok", "answer 5", False, None)
    peer.release.set()                                  # the hung call returns late: never handed back
    assert call.call(6, LONG) == ("ok", "answer 6", False, None) and call.collect() is None
    assert peer.calls == [1, "hang", 4, 5, 6] and call.abandoned == 1
    call.close()


def test_a_failing_call_is_an_error_and_leaves_nothing_pending():
    peer = Peer()
    call = BoundedCall(peer, 0.5)
    out = call.call("raise", LONG)
    assert out.status == "error" and isinstance(out.value, RuntimeError) and call.pending is None
    out = call.call("raise_timeout", LONG)       # fn's own TimeoutError is an error, not a late answer
    assert out.status == "error" and isinstance(out.value, TimeoutError) and call.pending is None
    assert call.call(7, LONG).status == "ok"
    call.close()


def test_abandon_after_must_be_positive():
    with pytest.raises(ValueError):
        BoundedCall(Peer(), 0.0)
