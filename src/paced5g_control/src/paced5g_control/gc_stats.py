"""How often Python's garbage collector ran in this process and how long it held the
interpreter (ROS-free).

A collection stops every thread of the process (it holds the GIL): on the mpc's or the
optimizer's 30 Hz path a full collection of a heap of rospy, numpy and casadi objects is a
pause the step cannot hide. :class:`GcStats` counts collections per generation and their
duration through ``gc.callbacks``, so a node can publish them with its counters and the effect
of realtime.freeze_gc can be measured in flight.
"""
import gc
import threading
import time


class GcStats:
    """Counts and times every collection from :meth:`install` on (until :meth:`remove`)."""

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.count = [0, 0, 0]         # collections per generation
        self.total = 0.0               # [s] summed duration
        self.max = 0.0                 # [s] longest one
        self._started = None
        self._lock = threading.Lock()

    def _callback(self, phase, info):
        if phase == "start":
            self._started = self.clock()
        elif self._started is not None:
            dt = self.clock() - self._started
            self._started = None
            with self._lock:
                self.count[min(int(info.get("generation", 0)), 2)] += 1
                self.total += dt
                self.max = max(self.max, dt)

    def install(self):
        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)
        return self

    def remove(self):
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def values(self):
        """{gc_gen0, gc_gen1, gc_gen2, gc_time_ms, gc_max_ms}: the counters a node publishes."""
        with self._lock:
            return {"gc_gen0": self.count[0], "gc_gen1": self.count[1], "gc_gen2": self.count[2],
                    "gc_time_ms": round(self.total * 1e3, 3), "gc_max_ms": round(self.max * 1e3, 3)}
