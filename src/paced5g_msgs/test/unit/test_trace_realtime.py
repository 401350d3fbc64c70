"""paced5g_msgs.trace (timing marks) and paced5g_msgs.realtime (scheduling class, gc)."""
import gc
import os
import subprocess
import sys
import threading

import pytest

from paced5g_msgs import realtime, trace


class FakeTime:
    def __init__(self, secs, nsecs):
        self.secs, self.nsecs = secs, nsecs


def test_stamp_ns_keeps_every_nanosecond():
    # float seconds of today's epoch lose nanoseconds; the Time's fields must not
    assert trace.stamp_ns(FakeTime(1766400000, 123456789)) == 1766400000123456789
    assert trace.stamp_ns(1.5) == 1500000000


def test_off_without_the_variable(tmp_path):
    t = trace.tracer("mpc", environ={})
    assert not t.enabled
    t.mark("step", 1, 2)          # does nothing, raises nothing
    assert list(tmp_path.iterdir()) == []


def test_marks_are_written_and_read_back(tmp_path):
    clock = iter([10.0, 10.5, 11.0]).__next__
    t = trace.Tracer(str(tmp_path / "n.csv"), clock=clock, period=60.0)
    t.mark("odom_rx", 7)
    t.mark("step", 9, 7)
    t.mark("cmd_out", 9, t=12.25)
    t.close()
    assert trace.read(str(tmp_path / "n.csv")) == [("odom_rx", 7, 0, 10.0), ("step", 9, 7, 10.5),
                                                    ("cmd_out", 9, 0, 12.25)]


def test_tracer_names_its_file_by_node_and_pid(tmp_path):
    t = trace.tracer("/edge/mpc", environ={trace.ENV: str(tmp_path / "tr")})
    t.mark("x", 1)
    t.close()
    path = tmp_path / "tr" / ("edge_mpc-%d.csv" % os.getpid())
    assert trace.read(str(path)) and trace.read(str(path))[0][:3] == ("x", 1, 0)


def test_a_removed_directory_stops_the_marks_without_killing_anything(tmp_path, capfd):
    d = tmp_path / "gone"
    d.mkdir()
    t = trace.Tracer(str(d / "n.csv"), period=0.01)
    t.mark("a", 1)
    (d / "n.csv").unlink()
    d.rmdir()
    t.mark("b", 2)
    for _ in range(500):                      # the flusher notices within a few periods
        if not t.enabled:
            break
        threading.Event().wait(0.01)
    assert not t.enabled
    t.mark("c", 3)                            # a no-op now
    t.close()
    assert "timing marks of this process stop here" in capfd.readouterr().err


def test_a_line_cut_by_a_kill_is_skipped(tmp_path):
    p = tmp_path / "cut.csv"
    p.write_text("a,1,0,1.0\nb,2,0,2.0\nc,3,0\nd,x,0,4.0\n")
    assert [m[0] for m in trace.read(str(p))] == ["a", "b"]


def test_marks_from_several_threads_are_all_kept(tmp_path):
    t = trace.Tracer(str(tmp_path / "m.csv"), period=0.001)   # the flusher swaps buffers meanwhile
    n, k = 2000, 4

    def work(i):
        for j in range(n):
            t.mark("e", i, j)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(k)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    t.close()
    marks = trace.read(str(tmp_path / "m.csv"))
    assert len(marks) == n * k
    assert sorted(m[2] for m in marks if m[1] == 3) == list(range(n))


def test_realtime_params_are_checked():
    assert realtime.params_from(None).priority == 20
    assert realtime.params_from({"priority": 0}).priority == 0
    with pytest.raises(ValueError):
        realtime.params_from({"priority": 100})
    with pytest.raises(ValueError):
        realtime.params_from({"gc_threshold": 0})
    with pytest.raises(ValueError):
        realtime.params_from({"prio": 1})


def test_promote_off_and_refused_are_not_errors():
    assert realtime.promote(0) is False
    # a child without the right to SCHED_FIFO (RLIMIT_RTPRIO 0, not root): refused, logged once
    code = ("import resource, os\n"
            "from paced5g_msgs import realtime\n"
            "if os.geteuid() == 0:\n"
            "    os.setuid(65534)\n"          # nobody: root could raise the limit again
            "resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))\n"
            "logs = []\n"
            "print(realtime.promote(10, logs.append), realtime.promote(10, logs.append), len(logs), "
            "realtime.promoted())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "1", "False"]


def test_promote_only_the_calling_thread():
    go, seen = threading.Event(), []

    def other():
        go.wait(10)
        seen.append(realtime.promoted())

    th = threading.Thread(target=other)
    th.start()                                   # started before: it keeps normal scheduling
    granted = realtime.promote(1)
    go.set()
    th.join()
    if not granted:
        pytest.skip("SCHED_FIFO not permitted here")
    try:
        assert realtime.promoted() and seen == [False]
        child = []                               # started after: it inherits the class (pthreads)
        th = threading.Thread(target=lambda: child.append(realtime.promoted()))
        th.start()
        th.join()
        assert child == [True]
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    assert not realtime.promoted()


def test_freeze_gc_moves_the_heap_out_of_the_collector():
    before = gc.get_threshold()
    try:
        frozen = realtime.freeze_gc(12345)
        assert frozen > 1000                     # this interpreter's modules and objects
        assert gc.get_threshold()[0] == 12345
        assert gc.get_count()[0] < 100           # the young generation starts empty
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)
