"""Is an edge command fresh enough, and newer than the last one flown? (onboard, ROS-free)

The edge and the drone do not share a clock, so a command's age cannot be read off its stamp.
What can: a = (onboard clock at receipt) - (header.stamp, edge clock) is the true age plus the
unknown, slowly varying clock offset. Its minimum over the last ``window`` seconds, a_min, is
the offset plus the quickest recent delivery; a command with a - a_min > ``max_age`` waited
that much longer than the quickest one did and is stale (``stale_age``): after a stall of the downlink the
released queue is refused, so it cannot take control back from the failsafe. Only commands that
pass enter the window, so a stale stream never raises a_min by itself, and a long silence keeps
the last minimum (the window is never emptied by time alone).

A clock step (edge or onboard) or a lasting rise of the base delay above ``max_age`` would make
every command stale forever. So when every command has been stale for ``resync_after`` seconds
while they keep arriving (no gap above ``max_age``) with a steady a (spread within ``max_age``:
a queue draining faster than real time has a falling a and does not qualify), the window
restarts on the current command (``resyncs``). The failsafe flies meanwhile. (A queue draining
less than ``max_age`` per ``resync_after`` faster than real time would qualify too: #13's bound
tells it apart.)

Order: a command whose seq is not newer than the last flown one's AND whose stamp is not newer
either is ``old_seq`` (a second line behind the tunnel's latest-only; a restarted MPC counts
from 1 again but stamps later, so it passes). If only such commands arrive for
``resync_after`` seconds, the order reference is forgotten (``seq_resyncs``); a freshness
resync forgets it too.

#13 refines the age bound with the tunnel's authenticated ping exchange (an RTT-based bound on
the true age instead of a_min); it replaces :meth:`CommandFreshness._age_verdict` only.
"""
import collections
import math
from dataclasses import dataclass

from paced5g_msgs.params import Params

STALE = "stale_age"   # not "stale": the tunnel's latest-only drops on the topic are counted so
OLD_SEQ = "old_seq"


@dataclass
class FreshnessParams(Params):
    SECTION = "freshness"

    enabled: bool = True       # False: no age check (the order check stays)
    window: float = 10.0       # [s] a_min is the minimum of a over this long
    max_age: float = 0.3       # [s] a - a_min above this: stale
    resync_after: float = 1.0  # [s] of nothing but refused commands before the reference restarts

    def check(self):
        if not (self.window > 0 and self.max_age > 0 and self.resync_after > 0):
            raise ValueError("freshness: window, max_age and resync_after must be positive")


class _RefusedRun:
    """Consecutive refusals of one kind: how long they have lasted while arriving steadily (no gap
    above ``max_gap``) with values within ``max_spread`` of each other; either breach restarts it."""

    def __init__(self, max_gap, max_spread=math.inf):
        self.max_gap, self.max_spread = max_gap, max_spread
        self.t0 = self.t_last = None
        self.lo = self.hi = 0.0

    def reset(self):
        self.t0 = self.t_last = None

    def add(self, now, value=0.0):
        """Record one refusal; returns how long the run has lasted [s]."""
        lo, hi = min(self.lo, value), max(self.hi, value)
        if self.t0 is None or now - self.t_last > self.max_gap or hi - lo > self.max_spread:
            self.t0, lo, hi = now, value, value
        self.t_last, self.lo, self.hi = now, lo, hi
        return now - self.t0


class CommandFreshness:
    """Verdicts on arriving commands. Times in seconds; ``now`` a monotonic onboard clock."""

    def __init__(self, params=None):
        self.p = params if isinstance(params, FreshnessParams) else FreshnessParams.from_dict(params)
        self._minima = collections.deque()     # (now, a), a increasing from the front: sliding minimum
        self._stale = _RefusedRun(self.p.max_age, self.p.max_age)
        self._old = _RefusedRun(self.p.max_age)
        self._last = None                      # (seq, stamp) of the last flown command
        self.resyncs = 0
        self.seq_resyncs = 0

    @property
    def a_min(self):
        """The current reference [s] (None before the first command)."""
        return self._minima[0][1] if self._minima else None

    def check(self, now, onboard_clock, stamp, seq):
        """None if the command may be flown, else STALE or OLD_SEQ. ``onboard_clock``: the drone's
        clock at receipt, ``stamp``: the command's header.stamp (edge clock), ``seq``: its seq."""
        a = float(onboard_clock) - float(stamp)
        if self.p.enabled and math.isfinite(a):
            verdict = self._age_verdict(now, a)
            if verdict is not None:
                return verdict
        if self._last is not None and seq <= self._last[0] and stamp <= self._last[1]:
            if self._old.add(now) < self.p.resync_after:
                return OLD_SEQ
            self.seq_resyncs += 1
            self._last = None
        self._old.reset()
        return None

    def flown(self, seq, stamp):
        """The arbiter flew this command: the order reference."""
        self._last = (seq, stamp)

    def _age_verdict(self, now, a):
        p, q = self.p, self._minima
        while len(q) > 1 and q[0][0] < now - p.window:   # expire, but never the last minimum
            q.popleft()
        if q and a - q[0][1] > p.max_age:
            if self._stale.add(now, a) < p.resync_after:
                return STALE
            q.clear()
            self._last = None
            self.resyncs += 1
        self._stale.reset()
        while q and q[-1][1] >= a:
            q.pop()
        q.append((now, a))
        return None
