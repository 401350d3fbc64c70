"""Per-topic delivery policies: a rate limit and the latest-only order filter (ROS-free)."""


class TokenBucket:
    """At most ``rate`` messages per second on average, bursts of up to ``burst``.

    ``rate <= 0`` disables the limit.
    """

    __slots__ = ("rate", "burst", "_tokens", "_t")

    def __init__(self, rate, burst=2.0):
        self.rate = float(rate)
        self.burst = max(1.0, float(burst))
        self._tokens = self.burst
        self._t = None

    def allow(self, now):
        if self.rate <= 0.0:
            return True
        if self._t is not None:
            self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate)
        self._t = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


class LatestOnly:
    """Passes a message only if it is newer than every message passed before.

    Order is the sender's message number within one sender session; ``reset`` starts over
    (a new session numbers from 1 again). ``enabled=False`` passes everything.
    """

    __slots__ = ("enabled", "last")

    def __init__(self, enabled=True):
        self.enabled = bool(enabled)
        self.last = 0

    def is_stale(self, number):
        return self.enabled and number <= self.last

    def delivered(self, number):
        if number > self.last:
            self.last = number

    def reset(self):
        self.last = 0
