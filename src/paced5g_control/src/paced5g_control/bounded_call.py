"""A blocking call (the mpc's optimizer service call) that never holds up the caller (ROS-free).

:meth:`BoundedCall.call` runs ``fn(arg)`` in a worker thread and waits at most ``timeout`` for
it. One call is outstanding at a time: while a late one is pending, the next calls return
"busy" at once (the MPC sends its fallback). A call can hang for good (the peer died with the
TCP connection left half-open, or a connect to a vanished host): a call pending longer than
``abandon_after`` is abandoned, ``on_abandon`` runs (the mpc closes the connection, which also
wakes a thread blocked reading it) and the next call goes to a fresh worker thread at once, so a
restarted peer is used from the first call after it is back. An abandoned worker is a daemon
thread that ends when its call returns, if ever; it never runs another call.
"""
import collections
import concurrent.futures
import queue
import threading
import time

Outcome = collections.namedtuple("Outcome", "status value abandoned")
Outcome.__doc__ = ("The result of one call: status 'ok' (value: fn's result), 'timeout' (still running; it is "
                   "now the pending call), 'busy' (a late call is pending: not called), 'error' (value: the "
                   "exception fn raised); abandoned: a hung call was abandoned first.")


class BoundedCall:
    def __init__(self, fn, abandon_after, on_abandon=None, clock=time.monotonic):
        if not abandon_after > 0:
            raise ValueError("BoundedCall: abandon_after must be > 0, got %r" % (abandon_after,))
        self.fn, self.abandon_after, self.on_abandon, self.clock = fn, float(abandon_after), on_abandon, clock
        self.pending = None            # (future, start time) of a call that outlived its timeout
        self.abandoned = 0
        self._jobs = None              # the current worker's queue (None: start one with the next call)

    def call(self, arg, timeout):
        """Outcome of ``fn(arg)`` within ``timeout`` seconds (never blocks longer)."""
        abandoned = False
        if self.pending is not None:
            fut, started = self.pending
            if fut.done():
                self.pending = None        # a late answer: its step is gone, it is dropped
            elif self.clock() - started > self.abandon_after:
                self._abandon()
                abandoned = True
            else:
                return Outcome("busy", None, False)
        fut, started = self._submit(arg), self.clock()
        try:
            return Outcome("ok", fut.result(timeout=timeout), abandoned)
        except concurrent.futures.TimeoutError:
            if not fut.done():             # (fn itself may raise a TimeoutError: then it is an error)
                self.pending = (fut, started)
                return Outcome("timeout", None, abandoned)
            return Outcome("error", fut.exception(), abandoned)
        except Exception as e:  # noqa: BLE001 - whatever fn raised is the caller's to count
            return Outcome("error", e, abandoned)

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
