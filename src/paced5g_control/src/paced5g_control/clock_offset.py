"""The onboard clock's offset from the edge's, from the command loop-backs (ROS-free, NTP-style).

A loop-back gives three times: ``t1`` the command's stamp (edge clock, taken before the solve),
``t2`` the drone's clock when its tunnel received the command (``ControlStamped.onboard_stamp``)
and ``t4`` the loop-back's arrival at the edge (edge clock). With ``offset = onboard - edge``:

    sample offset = t2 - (t1 + t4) / 2,   RTT = t4 - t1,   true offset in [t2 - t4, t2 - t1]

The midpoint assumes the down leg (t1 -> t2) as long as the up leg (t2 -> t4); it is off by
half their difference. The down leg includes the solve and the MPC's publishing (t1 is taken
before the solve), so even on a symmetric link the sample is biased by about +solve/2 (a few
ms); the interval, RTT wide, always holds the true offset.

The estimate is the median of the samples of the last ``window`` seconds (by arrival) whose RTT
is within ``rtt_margin`` of that window's fastest (the least queued, the tightest), and at
least the ``MIN_CANDIDATES`` fastest: one or two bogus ``t2`` (a corrupt stamp 100 s off) never
move a median of five. Its ``error`` is half the fastest RTT. A real step of the onboard clock
(an NTP correction on the drone) takes over once the new samples are the majority of the
candidates: about half a window later. ``synced`` once ``MIN_SAMPLES`` samples were seen since
the start or :meth:`restart`; when the window later thins out, the last estimate is kept.
"""
import collections
import math

MIN_SAMPLES = 3       # samples before the first estimate (a median of 3 outvotes one bogus stamp)
MIN_CANDIDATES = 5    # the median is taken over at least this many of the fastest samples
REASONS = ("no_onboard_stamp", "non_finite", "negative_rtt")


def median(values):
    """The median of a non-empty sequence of floats (numpy.median's: the mean of the middle two
    for an even count). Plain Python: this module and delay_estimator take medians of at most a
    few hundred floats per loop-back, where numpy's per-call overhead cost more than the sort."""
    s = sorted(values)
    n = len(s)
    return s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2.0


class ClockOffsetEstimator:
    """Median of the fastest loop-backs' NTP offsets over a sliding window (module docstring)."""

    def __init__(self, window=10.0, rtt_margin=0.01):
        if not (float(window) > 0.0 and float(rtt_margin) >= 0.0):
            raise ValueError("window must be > 0 and rtt_margin >= 0, got %r, %r" % (window, rtt_margin))
        self.window = float(window)
        self.rtt_margin = float(rtt_margin)
        self.offset = 0.0       # onboard clock - edge clock [s] (0 until synced)
        self.error = 0.0        # half the fastest RTT in the window [s]
        self.synced = False
        self.samples = 0        # samples used
        self.rejected_by = dict.fromkeys(REASONS, 0)
        self.changes = 0        # times the estimate moved by more than its error
        self.last_change = None  # (offset before, offset after) of the latest change
        self.restarts = 0
        self._window = collections.deque()   # arrivals [s edge]; _offsets and _rtts in step with it
        self._offsets = collections.deque()
        self._rtts = collections.deque()
        self._reported = None   # the estimate the latest change was measured from

    def restart(self):
        """Forget every sample (the odometry contradicted the estimate): unsynced until
        MIN_SAMPLES new ones arrived."""
        for q in (self._window, self._offsets, self._rtts):
            q.clear()
        self.synced = False
        self.restarts += 1

    def add(self, t1, t2, t4):
        """One loop-back: stamp ``t1`` [s edge], ``onboard_stamp`` ``t2`` [s onboard; 0: not
        provided], arrival ``t4`` [s edge]. Returns None when used, else the reason it was not."""
        t1, t2, t4 = float(t1), float(t2), float(t4)
        reason = None
        if t2 == 0.0:
            reason = "no_onboard_stamp"
        elif not (math.isfinite(t1) and math.isfinite(t2) and math.isfinite(t4)):
            reason = "non_finite"
        elif t4 < t1:
            reason = "negative_rtt"
        if reason is not None:
            self.rejected_by[reason] += 1
            return reason
        self.samples += 1
        w = self._window
        w.append(t4)
        self._offsets.append(t2 - 0.5 * (t1 + t4))
        self._rtts.append(t4 - t1)
        while w and w[0] < t4 - self.window:
            w.popleft()
            self._offsets.popleft()
            self._rtts.popleft()
        if len(w) >= MIN_SAMPLES:     # after a restart: MIN_SAMPLES new ones (the window was cleared)
            self._estimate()
        return None

    def _estimate(self):
        # the candidates: every sample within rtt_margin of the fastest, or the MIN_CANDIDATES
        # fastest if fewer (plain Python: per loop-back, on a few hundred floats, numpy's
        # per-call overhead cost more than the sort)
        rtts, offs = self._rtts, self._offsets
        fastest = min(rtts)
        limit = fastest + self.rtt_margin
        cand = [o for o, r in zip(offs, rtts) if r <= limit]
        if len(cand) < min(MIN_CANDIDATES, len(rtts)):
            pairs = sorted(zip(rtts, range(len(rtts)), offs))   # by round trip, ties by arrival
            cand = [o for _r, _i, o in pairs[:MIN_CANDIDATES]]
        self.offset = median(cand)
        self.error = 0.5 * fastest
        self.synced = True
        if self._reported is None:
            self._reported = self.offset
        elif abs(self.offset - self._reported) > max(self.error, self.rtt_margin):
            self.changes += 1
            self.last_change = (self._reported, self.offset)
            self._reported = self.offset

    def status(self):
        """Counters and state, flat (for diagnostics)."""
        d = {"offset": self.offset, "error": self.error, "synced": self.synced, "samples": self.samples,
             "changes": self.changes, "restarts": self.restarts}
        d.update(("skipped_" + k, v) for k, v in self.rejected_by.items())
        return d
