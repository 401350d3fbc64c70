"""Timing marks along the edge's real-time path, for benchmarks (ROS-free; off unless asked).

A benchmark (bench_edge.py) sets ``PACED5G_TRACE`` to a directory before it starts the edge
nodes; each process that calls :func:`tracer` then writes ``<dir>/<name>-<pid>.csv`` with one
line per mark, ``event,key,value,t``: ``t`` is ``time.monotonic()`` (one clock for every process
of the machine, so marks of different nodes can be joined), ``key`` and ``value`` are integers
that link the marks of one message across processes. Without the variable every mark is a call
of a function that does nothing (about 40 ns): the nodes keep their marks in production.

Keys (docs/interfaces.md, "Timing marks"): an odometry is known by its header stamp in
nanoseconds (the onboard clock; PredictedState.measurement_stamp carries it on), a command by
its header stamp in nanoseconds (the mpc step's stamp). The mpc's ``step`` mark has the
command as key and the odometry behind its state as value, which links the two chains.

Lines are buffered in memory and appended to the file by a daemon thread every
``FLUSH_PERIOD`` seconds and at exit, so a killed process loses at most that much.
"""
import atexit
import os
import sys
import threading
import time

ENV = "PACED5G_TRACE"
FLUSH_PERIOD = 0.5   # [s]


def stamp_ns(t):
    """A genpy/rospy Time (or float seconds) as integer nanoseconds: the key of a mark."""
    if hasattr(t, "secs"):
        return int(t.secs) * 1000000000 + int(t.nsecs)
    return int(round(float(t) * 1e9))


class _Off:
    enabled = False

    def mark(self, event, key=0, value=0, t=None):
        pass

    def close(self):
        pass


class Tracer:
    """Marks of one process, appended to ``path``."""

    enabled = True

    def __init__(self, path, clock=time.monotonic, period=FLUSH_PERIOD):
        self.path, self.clock, self.period = path, clock, period
        self._buf = []
        self._stop = threading.Event()
        self._lock = threading.Lock()          # one writer at a time (the flusher and close)
        open(path, "a").close()                # fail here, at start-up, if it cannot be written
        threading.Thread(target=self._flusher, name="trace", daemon=True).start()
        atexit.register(self.close)

    def mark(self, event, key=0, value=0, t=None):
        """Record ``event`` for ``key`` (and ``value``) at ``t`` (None: now)."""
        self._buf.append((event, key, value, self.clock() if t is None else t))

    def flush(self):
        with self._lock:
            buf, self._buf = self._buf, []     # list swap: marks taken meanwhile go to the new one
            if buf:
                with open(self.path, "a") as f:
                    f.write("".join("%s,%d,%d,%.9f\n" % m for m in buf))

    def _flusher(self):
        while not self._stop.wait(self.period):
            try:
                self.flush()
            except OSError as e:           # the directory went away: stop tracing, say so once
                self.enabled = False
                self.mark = _Off.mark.__get__(self)
                sys.stderr.write("trace: %s: %s; timing marks of this process stop here\n" % (self.path, e))
                return

    def close(self):
        self._stop.set()
        if self.enabled:
            try:
                self.flush()
            except OSError:
                pass                       # at exit: the directory is gone (reported by the flusher)


def tracer(name, environ=None):
    """The process's tracer: a :class:`Tracer` on ``$PACED5G_TRACE/<name>-<pid>.csv`` when the
    variable names a directory, else one whose marks do nothing."""
    directory = (os.environ if environ is None else environ).get(ENV, "")
    if not directory:
        return _Off()
    os.makedirs(directory, exist_ok=True)
    return Tracer(os.path.join(directory, "%s-%d.csv" % (name.strip("/").replace("/", "_"), os.getpid())))


def read(path):
    """The marks of one trace file as a list of (event, key, value, t)."""
    out = []
    with open(path) as f:
        for line in f:
            parts = line.rstrip("\n").split(",")
            if len(parts) != 4:
                continue                       # a line cut by a kill
            try:
                out.append((parts[0], int(parts[1]), int(parts[2]), float(parts[3])))
            except ValueError:
                continue
    return out
