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

The bound that an on-path attacker cannot stretch is :class:`LinkClock` (issue #13), applied by
the onboard endpoint to every datagram it delivers, before the arbiter sees it: the edge clock's
offset is bounded by the authenticated ping exchange (an interval no delay can move), and a
message whose worst-case age since its authenticated send time (the datagram header's
``time_ns``, taken after the solve) exceeds the latest RTT + ``transit_margin``, or in any case
``max_transit``, is refused (``too_old``), so a downlink held back and released never refreshes
the failsafe timer. The a_min check here stays as the second line: it also sees what the tunnel
cannot (a backlog inside the edge, before the send).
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
    # the tunnel's transit check (LinkClock, applied by the onboard endpoint)
    transit_margin: float = 0.15  # [s] a message whose worst-case age since its send time exceeds the
                                  # latest RTT + this: too_old (the Ts + margin: sent after the solve)
    max_transit: float = 0.5      # [s] worst-case age above this: too_old whatever the RTT (the
                                  # Crazyflie's own setpoint timeout; see the README, "The transit bound")
    clock_drift: float = 1e-3     # [s/s] how fast the two clocks may drift apart: the interval of the
                                  # offset widens by this (NTP slews each clock by at most 500 ppm)

    def check(self):
        if not (self.window > 0 and self.max_age > 0 and self.resync_after > 0):
            raise ValueError("freshness: window, max_age and resync_after must be positive")
        if not (self.transit_margin > 0 and self.max_transit > 0):
            raise ValueError("freshness: transit_margin and max_transit must be positive")
        if not 5e-4 <= self.clock_drift < 0.1:
            raise ValueError("freshness: clock_drift must be in [5e-4, 0.1) s/s (NTP alone slews a clock "
                             "by up to 5e-4), got %r" % (self.clock_drift,))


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


TOO_OLD = "too_old"     # the tunnel's transit check: held or delayed in transit
NO_CLOCK = "no_clock"   # no ping answered yet in this pairing: the age cannot be known


class LinkClock:
    """The peer's clock offset and the round trip, from authenticated pings; a datagram's transit age.

    A ping leaves at t1 (our monotonic clock); the peer's answer carries its wall clock t2 (when it
    was sent) in the authenticated header and arrives at t4. The answer left at some instant of
    [t1, t4] of our clock, so the offset theta (peer clock - ours) lies in [t2 - t4, t2 - t1]
    *whatever the delays were*: an attacker who holds pings, answers or both only widens that
    interval, never moves it off the truth. So the clock keeps the intersection of every ping's
    interval, widened by ``clock_drift`` per second of age (the clocks drift apart; NTP slews each
    by at most 500 ppm): held pings leave it where the fast ones put it. A new interval that does not
    overlap it cannot come from delays, only from a step of a clock (NTP): the intersection restarts
    on it (``steps``).

    A datagram the peer stamped s is at most  now - s + hi + drift * (time since the last ping)
    old (the worst case over the interval [lo, hi]); it is refused (``too_old``) when that exceeds
    min(latest RTT + ``transit_margin``, ``max_transit``). The RTT term follows a slow link (a delay
    of everything, pings too, which the edge's loop-back also sees); ``max_transit`` caps the age of
    any command flown, whatever an attacker does with the pings.

    The receive path inlines the check as  now * rate + cutoff > s  (``rate`` = 1 + drift).
    """

    def __init__(self, params=None, max_pings=16):
        self.p = params if isinstance(params, FreshnessParams) else FreshnessParams.from_dict(params)
        self._pings = collections.OrderedDict()   # wall-clock stamp [ns] of a ping -> t1 (monotonic)
        self._max_pings = max_pings
        self.rate = 1.0 + self.p.clock_drift
        self.steps = 0        # clock steps seen (intervals that did not overlap)
        self.reset()

    def reset(self):
        """Another peer instance: its clock may be another machine's."""
        self.lo = self.hi = self._t = None        # the intersection [s] (peer - ours) as of our time _t
        self.rtt = None                           # latest round trip [s]
        self.cutoff = None    # a datagram stamped s [s] is too old if now * rate + cutoff > s

    @property
    def theta(self):
        """The middle of the offset's interval [s] (None before a ping)."""
        return None if self.lo is None else (self.lo + self.hi) / 2.0

    @property
    def half_width(self):
        """Half the width of the offset's interval as of the last ping [s]."""
        return None if self.lo is None else (self.hi - self.lo) / 2.0

    def ping_sent(self, stamp_ns, now):
        """We sent a ping stamped ``stamp_ns`` (the header's time_ns) at ``now`` (monotonic)."""
        self._pings[stamp_ns] = now
        while len(self._pings) > self._max_pings:
            self._pings.popitem(last=False)

    def answer(self, echo_ns, peer_ns, now):
        """An authenticated answer to the ping stamped ``echo_ns``, sent at the peer's ``peer_ns``.
        Returns the round trip [s] or None (not one of our pings, or answered already)."""
        t1 = self._pings.pop(echo_ns, None)
        if t1 is None or now < t1:
            return None
        t2 = peer_ns * 1e-9
        lo, hi = t2 - now, t2 - t1
        if self.lo is not None:
            g = self.p.clock_drift * (now - self._t)
            plo, phi = self.lo - g, self.hi + g
            if lo <= phi and hi >= plo:
                lo, hi = max(lo, plo), min(hi, phi)
            else:
                self.steps += 1                    # a clock stepped: start again from this ping
        self.lo, self.hi, self._t = lo, hi, now
        r = now - t1
        self.rtt = r
        self.cutoff = hi - self.p.clock_drift * now - self.limit()
        return r

    def limit(self):
        """The largest worst-case age accepted now [s]."""
        return min(self.rtt + self.p.transit_margin, self.p.max_transit)

    def age(self, peer_ns, now):
        """How long ago (our clock) the peer sent a datagram stamped ``peer_ns``, by the middle of
        the interval [s]; None: no sample."""
        if self.lo is None:
            return None
        return now - peer_ns * 1e-9 + self.theta

    def worst_age(self, peer_ns, now):
        """The most it can be [s] (the edge of the interval, widened by the drift since); None: no sample."""
        if self.lo is None:
            return None
        return now - peer_ns * 1e-9 + self.hi + self.p.clock_drift * (now - self._t)

    def verdict(self, peer_ns, now):
        """None if a datagram stamped ``peer_ns`` may be delivered now, else NO_CLOCK or TOO_OLD
        (what the endpoint's inlined check decides)."""
        if self.cutoff is None:
            return NO_CLOCK
        return TOO_OLD if now * self.rate + self.cutoff > peer_ns * 1e-9 else None
