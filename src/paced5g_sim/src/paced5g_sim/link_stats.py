"""Counters of one direction of the emulated link (ROS-free): applied delays, delivery errors.

The histograms are fixed-bin so the relay can keep them at 1,000 datagrams/s for hours without
growing; the quantiles are bin edges, good to a bin width (2 ms for delays, 10 us for errors).
"""
import math
from dataclasses import dataclass

from paced5g_msgs.params import Params

ERROR_BIN = 1e-5                                 # delivery-error histogram: 10 us bins ...
ERROR_BINS = 2000                                # ... up to 20 ms (beyond: the overflow bin)


class Histogram:
    def __init__(self, lo, hi, bins):
        self.lo, self.hi, self.bins = float(lo), float(hi), int(bins)
        self.width = (self.hi - self.lo) / self.bins
        self.counts = [0] * self.bins
        self.under = self.over = 0

    def add(self, x):
        i = int((x - self.lo) / self.width)
        if i < 0:
            self.under += 1
        elif i >= self.bins:
            self.over += 1
        else:
            self.counts[i] += 1

    def edges(self):
        return [self.lo + i * self.width for i in range(self.bins + 1)]

    def quantile(self, q):
        """Upper edge of the bin holding quantile q (None when empty; inf if in the overflow)."""
        n = sum(self.counts) + self.under + self.over
        if n == 0:
            return None
        need, acc = q * n, self.under
        if acc >= need and self.under:
            return self.lo
        for i, c in enumerate(self.counts):
            acc += c
            if acc >= need:
                return self.lo + (i + 1) * self.width
        return math.inf


class Running:
    """Welford mean / std, min, max."""

    def __init__(self):
        self.n, self.mean, self._m2 = 0, 0.0, 0.0
        self.min, self.max = math.inf, -math.inf

    def add(self, x):
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self._m2 += d * (x - self.mean)
        self.min, self.max = min(self.min, x), max(self.max, x)

    @property
    def std(self):
        return math.sqrt(self._m2 / self.n) if self.n > 1 else 0.0


@dataclass
class HistogramParams(Params):
    """A profile's ``histogram`` of applied delays: ``bins`` fixed bins up to ``max`` [s]."""

    SECTION = "link profile histogram"

    max: float = 0.3      # 2 ms bins up to 300 ms by default
    bins: int = 150

    def check(self):
        if not (self.max > 0 and self.bins >= 1):
            raise ValueError("%s: max must be > 0 and bins >= 1, got %r, %r" % (self.SECTION, self.max, self.bins))


class ChannelStats:
    COUNTERS = ("received", "delivered", "dropped_loss", "dropped_outage", "dropped_no_peer", "dropped_send_error",
                "duplicated", "reordered", "delayed", "held_in_order",
                # injected at run time (paced5g_sim.link_faults)
                "dropped_fault_outage", "dropped_fault_loss", "stalled", "fault_delayed")

    def __init__(self, histogram=None):
        """``histogram``: HistogramParams, or its mapping (None: the defaults)."""
        h = histogram if isinstance(histogram, HistogramParams) else HistogramParams.from_dict(histogram)
        self.c = dict.fromkeys(self.COUNTERS, 0)
        self.delay = Running()            # applied delay: departure - arrival, as measured [s]
        self.scheduled = Running()        # drawn delay (after FIFO holding) [s]
        self.error = Running()            # departure - scheduled departure [s]
        self.hist = Histogram(0.0, h.max, h.bins)
        self.err_hist = Histogram(0.0, ERROR_BIN * ERROR_BINS, ERROR_BINS)

    def as_dict(self):
        d = dict(self.c)
        ok = self.delay.n > 0
        d.update(delay_mean=self.delay.mean if ok else None, delay_std=self.delay.std if ok else None,
                 delay_min=self.delay.min if ok else None, delay_max=self.delay.max if ok else None,
                 scheduled_delay_mean=self.scheduled.mean if ok else None,
                 delivery_error_mean=self.error.mean if ok else None,
                 delivery_error_p50=self.err_hist.quantile(0.5) if ok else None,
                 delivery_error_p99=self.err_hist.quantile(0.99) if ok else None,
                 delivery_error_max=self.error.max if ok else None,
                 histogram_edges=self.hist.edges(), histogram_counts=list(self.hist.counts),
                 histogram_overflow=self.hist.over)
        return d
