"""When the MPC steps: a fixed rate, optionally nudged onto fresh odometry (ROS-free).

With ``max_wait = 0`` a step runs on every period boundary (a plain timer). With
``max_wait > 0`` the step at a boundary waits up to ``max_wait`` for the next prediction to
arrive and runs at once when it does: the state it solves from is then at most a few
hundred microseconds old instead of up to one odometry period (10 ms at 100 Hz), which is
that much less edge latency from odometry to command. The boundaries stay on the fixed grid,
so the command rate is exactly ``1 / period`` on average; a step that overruns by more than a
period resynchronises the grid (counted) instead of bursting to catch up.
"""


class StepClock:
    def __init__(self, period, max_wait=0.0, start=0.0):
        if not period > 0 or not 0.0 <= max_wait < period:
            raise ValueError("StepClock: need period > 0 and 0 <= max_wait < period (got %r, %r)" % (period, max_wait))
        self.period = float(period)
        self.max_wait = float(max_wait)
        self.next_due = float(start)
        self.resyncs = 0

    def window(self):
        """(earliest, latest) start of the next step, monotonic seconds."""
        return self.next_due, self.next_due + self.max_wait

    def stepped(self, now):
        """Record that the step due at ``next_due`` ran, finishing at ``now``."""
        self.next_due += self.period
        if now > self.next_due + self.period:
            self.resyncs += 1
            self.next_due = now
