"""A blocking call (the mpc's optimizer service call) that never holds up the caller (ROS-free).

:meth:`BoundedCall.call` runs ``fn(arg)`` in a worker thread and waits at most ``timeout`` for
it. One call is outstanding at a time: while a late one is pending, the next calls return
"busy" at once (the MPC sends its fallback), never waiting for it. A late answer is not wasted:
once the pending call has ended, :meth:`BoundedCall.collect` (or the next :meth:`call`, in its
``late``) hands it back with the ``tag`` it was called with (the mpc tags a call with the step
it was solved for), so the caller can still fly the plan it carries. A call can hang for good
(the peer died with the TCP connection left half-open, or a connect to a vanished host): a call
pending longer than ``abandon_after`` is abandoned, ``on_abandon`` runs (the mpc closes the
connection, which also wakes a thread blocked reading it) and the next call goes to a fresh
worker thread at once, so a restarted peer is used from the first call after it is back. An
abandoned worker is a daemon thread that ends when its call returns, if ever; it never runs
another call, and its answer is never handed back. ``on_worker_start`` runs first in every new
worker thread (the mpc promotes it to its real-time priority there).
"""
import collections
import concurrent.futures
import queue
import threading
import time

Outcome = collections.namedtuple("Outcome", "status value abandoned late")
Outcome.__new__.__defaults__ = (None,)
Outcome.__doc__ = ("The result of one call: status 'ok' (value: fn's result), 'timeout' (still running; it is "
                   "now the pending call), 'busy' (a late call is pending: not called), 'error' (value: the "
                   "exception fn raised); abandoned: a hung call was abandoned first; late: the Late outcome of "
                   "the previous call, when it had ended since and was not collected yet (else None).")

Late = collections.namedtuple("Late", "tag status value")
Late.__doc__ = ("A call that outlived its timeout and has ended since: its tag, status 'ok' (value: fn's "
                "result) or 'error' (value: the exception).")

_Pending = collections.namedtuple("_Pending", "future started tag")


class BoundedCall:
    def __init__(self, fn, abandon_after, on_abandon=None, clock=time.monotonic, on_worker_start=None):
        if not abandon_after > 0:
            raise ValueError("BoundedCall: abandon_after must be > 0, got %r" % (abandon_after,))
        self.fn, self.abandon_after, self.on_abandon, self.clock = fn, float(abandon_after), on_abandon, clock
        self.on_worker_start = on_worker_start
        self.pending = None            # _Pending (future, start time, tag) of a call that outlived its timeout
        self.abandoned = 0
        self._jobs = None              # the current worker's queue (None: start one with the next call)

    def collect(self):
        """The pending call as a :class:`Late` if it has ended since (it is no longer pending
        then), else None (none pending, or still running). Never blocks."""
        p = self.pending
        if p is None or not p.future.done():
            return None
        self.pending = None
        e = p.future.exception()
        return Late(p.tag, "ok", p.future.result()) if e is None else Late(p.tag, "error", e)

    def call(self, arg, timeout, tag=None):
        """Outcome of ``fn(arg)`` within ``timeout`` seconds (never blocks longer); ``tag`` comes
        back with its answer if that is late (:meth:`collect`)."""
        late = self.collect()
        abandoned = False
        if self.pending is not None:       # still running
            if self.clock() - self.pending.started > self.abandon_after:
                self._abandon()
                abandoned = True
            else:
                return Outcome("busy", None, False, late)
        fut, started = self._submit(arg), self.clock()
        try:
            return Outcome("ok", fut.result(timeout=timeout), abandoned, late)
        except concurrent.futures.TimeoutError:
            if not fut.done():             # (fn itself may raise a TimeoutError: then it is an error)
                self.pending = _Pending(fut, started, tag)
                return Outcome("timeout", None, abandoned, late)
            return Outcome("error", fut.exception(), abandoned, late)
        except Exception as e:  # noqa: BLE001 - whatever fn raised is the caller's to count
            return Outcome("error", e, abandoned, late)

    def close(self):
        """Let the worker end (after its current call, if any)."""
        if self._jobs is not None:
            self._jobs.put(None)
            self._jobs = None

    def _abandon(self):
        self.abandoned += 1
        self.pending = None
        self.close()                       # that worker is stuck; the next call gets a new one
        if self.on_abandon is not None:
            self.on_abandon()

    def _submit(self, arg):
        if self._jobs is None:
            self._jobs = queue.Queue()
            threading.Thread(target=self._work, args=(self._jobs,), name="bounded_call", daemon=True).start()
        fut = concurrent.futures.Future()
        self._jobs.put((fut, arg))
        return fut

    def _work(self, jobs):
        if self.on_worker_start is not None:
            try:
                self.on_worker_start()
            except Exception:  # noqa: BLE001 - a set-up hook must never cost the worker
                pass
        while True:
            job = jobs.get()
            if job is None:
                return
            fut, arg = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(self.fn(arg))
            except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
                fut.set_exception(e)
