"""Real-time settings of a control-path process: a real-time scheduling class for the threads that
must run on time, and garbage collection kept off the control path (ROS-free).

Parameters: the mapping ``realtime`` read by relative name (like ``master_watch``; see
:class:`RealtimeParams`). Absent: the defaults.

- ``priority`` > 0: :func:`promote` puts the calling thread in SCHED_FIFO at that priority when the
  process may (root, CAP_SYS_NICE, or an RLIMIT_RTPRIO at least that high; in Kubernetes the
  container's securityContext adds SYS_NICE). Refused: the thread stays at normal priority and the
  refusal is logged once, never an error. Each node promotes only the threads of its 30 Hz path
  (the mpc's step loop and its optimizer-call worker, the optimizer's service thread, the
  estimator's and tunnel's receive threads) and never a busy loop: every one of them blocks
  between messages, so the kernel's RT throttling (95 % of each second) is never reached.
  A thread started by a promoted one inherits its class (the pthreads default): promote a thread
  after it has started the threads that must stay at normal priority.
- ``gc_freeze``: after start-up, :func:`freeze_gc` collects once, moves every object that exists
  then into the permanent generation (``gc.freeze``, Python >= 3.7) and raises the first
  generation's threshold, so the collector that runs during flight walks only the few young
  objects of one step instead of the whole heap of rospy, numpy and casadi modules.
"""
import dataclasses
import gc
import os
import threading

from paced5g_msgs.params import Params

_refused = []     # logged once per process


@dataclasses.dataclass
class RealtimeParams(Params):
    """The ``realtime`` section."""

    SECTION = "realtime"
    priority: int = 20          # SCHED_FIFO priority of the control-path threads (0: normal scheduling)
    gc_freeze: bool = True      # gc.freeze() after start-up and a higher gen-0 threshold
    gc_threshold: int = 50000   # allocations between two young-generation collections (Python's 700)

    def check(self):
        if not 0 <= self.priority <= 99:
            raise ValueError("realtime: priority must be in 0..99 (0: off), got %r" % (self.priority,))
        if self.gc_threshold < 1:
            raise ValueError("realtime: gc_threshold must be >= 1, got %r" % (self.gc_threshold,))


def promote(priority, log=None):
    """SCHED_FIFO at ``priority`` for the calling thread; True if granted (``log``: called once
    per process with the reason it was not)."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))   # 0: this thread (Linux)
        return True
    except (OSError, ValueError) as e:
        if not _refused:
            _refused.append(str(e))
            if log is not None:
                log("realtime: SCHED_FIFO %d refused (%s); thread %s stays at normal priority"
                    % (priority, e, threading.current_thread().name))
        return False


def promoted():
    """True when the calling thread runs in SCHED_FIFO."""
    return hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) == os.SCHED_FIFO


def freeze_gc(threshold):
    """Collect once, freeze what exists, and collect the young generation every ``threshold``
    allocations; returns the number of objects frozen."""
    gc.collect()
    gc.freeze()
    _, g1, g2 = gc.get_threshold()
    gc.set_threshold(int(threshold), g1, g2)
    return gc.get_freeze_count()


def params_from(value):
    """RealtimeParams from the ``realtime`` parameter (a mapping; None: the defaults)."""
    return RealtimeParams.from_dict(value or {})
