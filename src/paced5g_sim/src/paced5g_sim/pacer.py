"""Real-time pacing of fixed simulation steps (ROS-free).

Step k is due at wall time ``wall0 + k * dt / rtf``. The loop runs every step that is due
and sleeps until the next one, so short stalls are caught up (sim time stays exact). A stall
longer than ``max_lag`` is not caught up: the schedule is shifted and the overrun counted,
which is better than a burst of hundreds of steps with stale commands.
"""
import time


class Pacer:
    def __init__(self, dt, rtf=1.0, max_lag=0.1, clock=time.monotonic):
        if not (dt > 0 and rtf > 0 and max_lag > 0):
            raise ValueError("pacer: need dt > 0, rtf > 0, max_lag > 0 (got %r, %r, %r)" % (dt, rtf, max_lag))
        self.period = dt / rtf
        self.max_lag = max_lag
        self.clock = clock
        self.wall0 = None
        self.overruns = 0
        self.skipped_time = 0.0   # wall time dropped from the schedule by overruns [s]
        self.max_late = 0.0       # worst lateness of a step that was caught up [s]

    def start(self, steps_done=0):
        self.wall0 = self.clock() - steps_done * self.period

    def due(self, steps_done):
        """How many steps to run now."""
        now = self.clock()
        late = now - (self.wall0 + steps_done * self.period)
        if late > self.max_lag:
            self.overruns += 1
            self.skipped_time += late
            self.wall0 += late
            late = 0.0
        if late < 0.0:
            return 0
        self.max_late = max(self.max_late, late)
        return int(late / self.period + 1e-9) + 1

    def sleep_time(self, steps_done):
        """Seconds until the next step is due (<= 0: due now)."""
        return self.wall0 + steps_done * self.period - self.clock()
