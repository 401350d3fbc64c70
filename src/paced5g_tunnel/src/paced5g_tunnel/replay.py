"""Sliding anti-replay window over 64-bit sequence numbers (RFC 4303 style, ROS-free).

Accepts each ``seq`` at most once, and any ``seq`` within ``size`` of the highest one seen, so
datagrams reordered by the network are still accepted while duplicates and replays are not.
``check`` runs before authentication (cheap), ``update`` only after it succeeded, so forged
packets never move the window. ``seal_through`` refuses everything up to a sequence number for
good: a session first seen by this process may have older datagrams, never seen here, inside
the window (recordings), and nothing at or below the datagram that confirmed it is wanted.
"""


class ReplayWindow:
    __slots__ = ("size", "top", "_mask", "_full")

    def __init__(self, size=1024):
        if size < 64:
            raise ValueError("replay window must be >= 64 packets, got %r" % (size,))
        self.size = int(size)
        self.top = 0        # highest accepted seq (0: none yet; seq 0 is never valid)
        self._mask = 0      # bit i set: seq top - i was accepted
        self._full = (1 << self.size) - 1

    def check(self, seq):
        """True if ``seq`` would be accepted (new and not too old)."""
        if seq > self.top:
            return True
        d = self.top - seq
        return d < self.size and seq > 0 and not (self._mask >> d) & 1

    def seal_through(self, seq):
        """From now on refuse every ``seq`` <= ``seq`` (and anything the window already refused)."""
        if seq >= self.top:
            self.top, self._mask = seq, self._full
        else:
            self._mask |= self._full & ~((1 << (self.top - seq)) - 1)

    def update(self, seq):
        """Record ``seq`` as accepted (call after ``check`` and authentication)."""
        if seq > self.top:
            shift = seq - self.top
            self._mask = ((self._mask << shift) | 1) & self._full if shift < self.size else 1
            self.top = seq
        else:
            self._mask |= 1 << (self.top - seq)
