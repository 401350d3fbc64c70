"""Models of one direction of an emulated 5G link, and its counters (ROS-free, no sockets).

A :class:`Channel` decides, for each datagram entering at time t (seconds since the channel
started), whether it is lost and when each copy leaves: ``admit(t)`` returns the departure
times (none, one, or two with a duplicate). The UDP relay (:mod:`paced5g_sim.link_relay`)
sends at those times and reports back with ``delivered(...)``; :meth:`Channel.simulate` does
the same offline for tests. The models live in :mod:`paced5g_sim.link_delay` and
:mod:`paced5g_sim.link_loss`, the counters in :mod:`paced5g_sim.link_stats`; this module is the
channel and the profile files, both read as typed dataclasses (:mod:`paced5g_msgs.params`).

Per-direction configuration (a mapping; see config/link_profiles/*.yaml):

    delay:     {model: constant, value: 0.030}
               {model: normal | lognormal | shifted_gamma, mean: 0.031, jitter: 0.005, min: 0.02,
                correlation: 0.0}          # correlation: AR(1) of successive delays (normal, lognormal)
               {model: trace, file: delays.csv, column: delay, unit: s | ms, loop: true}
    loss:      {model: none} | {model: bernoulli, p: 0.01}
               {model: gilbert_elliott, p_gb: 0.01, p_bg: 0.3, loss_good: 0.0, loss_bad: 1.0}
               {model: gilbert_elliott, rate: 0.02, mean_burst: 3}   # same, from rate and burst
    duplicate: 0.0        # probability that a datagram is sent twice (the copy draws its own delay)
    reorder:   false      # false: first in, first out (a later datagram never overtakes, as with
                          # 5G's in-order delivery); true: each copy leaves at its own drawn time,
                          # so reordering happens exactly when the drawn delays imply it
    outages:   [{start: 20.0, duration: 2.0, period: 0}]  # nothing enters or leaves meanwhile

Faults at run time (a delay step, a stall that releases a burst, an outage, extra loss) are
:class:`paced5g_sim.link_faults.Fault`s: :meth:`Channel.inject` applies one from a time on,
:meth:`Channel.retime` re-decides a datagram already in flight, and :meth:`Channel.simulate`
takes them as ``(time, fault)`` pairs, exactly as the relay applies them.

Everything random is seeded per direction and per purpose (delay, loss, duplication), so a
run is reproducible and changing the loss model does not change the delays drawn.
"""
import math
import os
import random
from dataclasses import dataclass, field

from paced5g_msgs.params import Params, from_mapping
from paced5g_sim.link_delay import make_delay
from paced5g_sim.link_faults import FaultWindows
from paced5g_sim.link_loss import Outages, make_loss
from paced5g_sim.link_stats import ChannelStats, HistogramParams


def _rng(seed, *purpose):
    return random.Random("paced5g-link/%s/%s" % (seed, "/".join(purpose)))


@dataclass
class Direction:
    """One direction's mapping; ``delay`` and ``loss`` are passed on to their model's constructor."""

    delay: dict = field(default_factory=dict)      # {} or null: constant 0
    loss: dict = field(default_factory=dict)       # {} or null: none
    duplicate: float = 0.0
    reorder: bool = False
    outages: list = field(default_factory=list)


class Channel:
    """One direction: loss, outages, delay, duplication, ordering; plus its counters."""

    def __init__(self, cfg, seed=1, name="up", base_dir="", histogram=None):
        """``cfg``: a :class:`Direction` mapping (see the module docstring)."""
        d = from_mapping(Direction, cfg, "link direction %s" % name)
        self.name = name
        self.delay = make_delay(d.delay, _rng(seed, name, "delay"), base_dir)
        self.loss = make_loss(d.loss, _rng(seed, name, "loss"))
        self.p_dup = d.duplicate
        self.reorder = d.reorder
        self.outages = Outages(d.outages)
        if not 0.0 <= self.p_dup <= 1.0:
            raise ValueError("link direction %s: duplicate must be in [0, 1]" % name)
        self._dup_rng = _rng(seed, name, "duplicate")
        self.stats = ChannelStats(histogram)
        self.faults = FaultWindows(seed, name)
        self._seq = 0
        self._last_departure = -math.inf
        self._max_seq_out = -1

    def admit(self, t):
        """A datagram enters at ``t`` [s]. Returns [(departure time, entry seq)] for each copy to send."""
        st = self.stats.c
        st["received"] += 1
        seq = self._seq
        self._seq += 1
        if self.outages.active(t):
            st["dropped_outage"] += 1
            return []
        if self.faults.outage(t):
            st["dropped_fault_outage"] += 1
            return []
        if self.loss.lost():
            st["dropped_loss"] += 1
            return []
        if self.faults.lost(t):
            st["dropped_fault_loss"] += 1
            return []
        extra = self.faults.extra_delay(t)
        if extra > 0:
            st["fault_delayed"] += 1
        copies = 2 if self.p_dup > 0 and self._dup_rng.random() < self.p_dup else 1
        out = []
        for _ in range(copies):
            d = self.delay.draw()
            if d is None:                      # the trace marks this datagram lost
                st["dropped_loss"] += 1
                return []
            dep = self._release(t + d + extra)
            if not self.reorder and dep < self._last_departure:
                dep = self._release(self._last_departure)     # FIFO: wait behind the one before
                st["held_in_order"] += 1
            if self.outages.active(dep):
                st["dropped_outage"] += 1
                continue
            if self.faults.outage(dep):
                st["dropped_fault_outage"] += 1
                continue
            self._last_departure = max(self._last_departure, dep)
            out.append((dep, seq))
        if len(out) == 2:
            st["duplicated"] += 1
        return out

    def inject(self, fault, now):
        """Apply a :class:`~paced5g_sim.link_faults.Fault` asked for at ``now`` [s] if it concerns
        this direction; returns its window (start, end), or None."""
        if not fault.applies_to(self.name):
            return None
        return self.faults.add(fault, now)

    def _release(self, dep):
        """``dep``, or the end of the stall that holds a datagram due then (counted)."""
        released = self.faults.release(dep)
        if released > dep:
            self.stats.c["stalled"] += 1
        return released

    def retime(self, dep):
        """A datagram already in flight, due at ``dep``, after a fault was injected: its new
        departure (a stall holds it until the stall ends), or None when an outage drops it (counted)."""
        released = self._release(dep)
        if self.faults.outage(released):
            self.stats.c["dropped_fault_outage"] += 1
            return None
        self._last_departure = max(self._last_departure, released)
        return released

    def delivered(self, seq, t_in, t_due, t_out):
        """A copy entered at ``t_in``, due at ``t_due``, actually left at ``t_out``."""
        s = self.stats
        s.c["delivered"] += 1
        if t_due > t_in:
            s.c["delayed"] += 1
        if seq < self._max_seq_out:
            s.c["reordered"] += 1
        self._max_seq_out = max(self._max_seq_out, seq)
        s.delay.add(t_out - t_in)
        s.scheduled.add(t_due - t_in)
        err = t_out - t_due
        s.error.add(err)
        s.err_hist.add(err)
        s.hist.add(t_out - t_in)

    def simulate(self, arrivals, faults=()):
        """Offline: admit each arrival time, deliver every copy exactly on time, in departure order.
        ``faults``: ``(time, Fault)`` pairs, each injected at its time as the relay does (the
        copies still in flight then are re-timed).

        Returns [(departure, entry seq, arrival)] in the order they leave.
        """
        events = sorted([(t, 1, None) for t in arrivals] + [(t, 0, f) for t, f in faults], key=lambda e: e[:2])
        pending, out = [], []
        for t, is_arrival, fault in events:
            gone = [p for p in pending if p[0] <= t]             # left before this event
            out.extend(gone)
            pending = [p for p in pending if p[0] > t]
            if is_arrival:
                pending.extend((dep, seq, t) for dep, seq in self.admit(t))
            elif self.inject(fault, t) is not None:
                pending = [(d, seq, t_in) for d, seq, t_in in ((self.retime(dep), seq, t_in)
                                                                for dep, seq, t_in in sorted(pending)) if d is not None]
        out.extend(pending)
        out.sort()
        for dep, seq, t in out:
            self.delivered(seq, t, dep, dep)
        return out


@dataclass
class LinkProfile(Params):
    """A file of config/link_profiles: the two directions, and the histogram both keep."""

    SECTION = "link profile"

    up: dict = None
    down: dict = None
    name: str = ""                  # default: the file's name
    description: str = ""
    histogram: HistogramParams = field(default_factory=HistogramParams)   # {max: [s], bins: n}
    base_dir: str = field(default="", init=False)   # a trace file's path is relative to the profile

    def check(self):
        if not (isinstance(self.up, dict) and isinstance(self.down, dict)):
            raise ValueError("link profile %s: needs 'up' and 'down' mappings" % self.name)


def load_profile(name_or_path):
    """The :class:`LinkProfile` of config/link_profiles/<name>.yaml, or of a path."""
    import yaml

    from paced5g_sim import paths

    path = paths.resolve(name_or_path, "link_profiles")
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    if isinstance(raw, dict):
        raw.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    prof = LinkProfile.from_dict(raw, "link profile %s" % path)
    prof.base_dir = os.path.dirname(os.path.abspath(path))
    return prof


def channels(profile, seed=1):
    """The (up, down) Channels of a loaded :class:`LinkProfile`, independently seeded."""
    h, base = profile.histogram, profile.base_dir
    return (Channel(profile.up, seed, "up", base, h), Channel(profile.down, seed, "down", base, h))
