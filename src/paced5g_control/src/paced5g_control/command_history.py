"""Which commands act on the drone between an odometry and the landing of the next one (ROS-free).

The MPC's commands (``cmd_stamped``) are recorded as they are sent; their loop-backs
(``cmd_old``) as they arrive at the edge. Odometry and loop-backs come up the same link, so the
command the drone was applying when an odometry was taken is the newest one whose loop-back
reached the edge before that odometry did. "Newest" is the highest seq (the onboard tunnel only
ever applies increasing seqs); without reordering on the uplink this is simply the last
loop-back by arrival order, and with reordering it is not fooled by a late old one.

Times are edge-clock seconds. The durations handed to the predictor assume every command takes
about the same time to reach the drone: command j then acts for ``stamp[j+1] - stamp[j]``
(its own ``duration`` for the newest). The time the drone had already spent on the applied
command when the odometry was taken is ``elapsed = odometry arrival - loop-back arrival`` (both
came up the same link); :meth:`CommandHistory.commands_since` skips it, and if it exceeds that
command's span (its successor's loop-back was lost or is late) moves on to the successors.

Memory is bounded: at most ``maxlen`` commands and loop-back arrivals are kept.
"""
import bisect
import collections
import math

import numpy as np

Command = collections.namedtuple("Command", "seq stamp u duration")
Command.__doc__ = "A command: seq, stamp [s edge time], u = [F N, phi_d rad, theta_d rad], duration [s]."

COUNTERS = ("recorded", "restarts", "duplicate_command", "stale_command", "invalid_command", "late_command",
            "evicted",
            "loopbacks", "unknown_loopback", "duplicate_loopback", "reordered_loopback", "mismatch_loopback")


class CommandHistory:
    """Commands sent and their loop-backs, answering which inputs act after a measurement."""

    def __init__(self, maxlen=256):
        if int(maxlen) < 2:
            raise ValueError("maxlen must be >= 2")
        self.maxlen = int(maxlen)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._reset()

    def _reset(self):
        self._seqs = []              # sorted seqs of the kept commands
        self._cmds = {}              # seq -> Command
        self._looped = set()         # seqs whose loop-back arrived (among the kept commands)
        # loop-backs in arrival order: (arrival, seq, highest seq looped back so far)
        self._arrivals = collections.deque(maxlen=self.maxlen)

    def __len__(self):
        return len(self._seqs)

    @property
    def newest(self):
        """The newest command recorded, or None."""
        return self._cmds[self._seqs[-1]] if self._seqs else None

    def get(self, seq):
        return self._cmds.get(seq)

    def record_command(self, seq, stamp, u, duration):
        """Record a command as sent. Returns "ok", "restart", "late", "duplicate", "stale" or "invalid".

        Seqs and stamps must rise together. A seq at or below the newest one with a LATER stamp
        means the MPC restarted (its seq starts again at 1): the history is cleared first
        ("restart"). An unknown older seq whose stamp fits between its neighbours' is an old
        command learnt late, e.g. from its own loop-back: it is inserted ("late"). A known seq
        with the same stamp is a "duplicate"; anything else contradicts the order ("stale",
        e.g. from an MPC run before a restart) and is dropped.
        """
        seq, stamp, duration = int(seq), float(stamp), float(duration)
        u = np.array(u, dtype=float).reshape(-1)
        if u.shape != (3,) or not (np.all(np.isfinite(u)) and math.isfinite(stamp)
                                   and math.isfinite(duration) and duration >= 0.0):
            return self._count("invalid")
        newest = self.newest
        status = "ok"
        if newest is not None and seq <= newest.seq and stamp > newest.stamp:
            self.counters["restarts"] += 1
            self._reset()
            status = "restart"
        elif seq in self._cmds:
            return self._count("duplicate" if self._cmds[seq].stamp == stamp else "stale")
        elif newest is not None:
            i = bisect.bisect_left(self._seqs, seq)
            lo = self._cmds[self._seqs[i - 1]].stamp if i > 0 else -math.inf
            hi = self._cmds[self._seqs[i]].stamp if i < len(self._seqs) else math.inf
            if not lo <= stamp <= hi:
                return self._count("stale")
            if i < len(self._seqs):
                status = self._count("late")
        bisect.insort(self._seqs, seq)
        self._cmds[seq] = Command(seq, stamp, u, duration)
        self.counters["recorded"] += 1
        while len(self._seqs) > self.maxlen:
            old = self._seqs.pop(0)
            del self._cmds[old]
            self._looped.discard(old)
            self.counters["evicted"] += 1
        return status

    def _count(self, status):
        self.counters[status + "_command"] += 1
        return status

    def record_loopback(self, seq, arrival, stamp=None):
        """Record a loop-back arriving at ``arrival`` [s]. Returns "ok", "reordered", "duplicate",
        "mismatch" (``stamp`` given and not the recorded command's: another MPC run's) or
        "unknown" (seq not recorded: the caller may record it from the loop-back's payload and
        call again). Only "ok" and "reordered" loop-backs count for :meth:`applied_seq`."""
        seq, arrival = int(seq), float(arrival)
        if seq not in self._cmds:
            self.counters["unknown_loopback"] += 1
            return "unknown"
        if stamp is not None and float(stamp) != self._cmds[seq].stamp:
            self.counters["mismatch_loopback"] += 1
            return "mismatch"
        if seq in self._looped:
            self.counters["duplicate_loopback"] += 1
            return "duplicate"
        self._looped.add(seq)
        self.counters["loopbacks"] += 1
        top = self._arrivals[-1][2] if self._arrivals else None
        status = "ok"
        if top is not None and seq < top:
            self.counters["reordered_loopback"] += 1
            status = "reordered"
        self._arrivals.append((arrival, seq, seq if top is None else max(top, seq)))
        return status

    def applied_seq(self, at=None):
        """Seq of the command being applied on board when an odometry that reached the edge at
        ``at`` [s] was taken: the highest seq looped back by then (None: no loop-back yet;
        ``at`` None: all so far)."""
        for arrival, _seq, top in reversed(self._arrivals):
            if at is None or arrival <= at:
                return top
        return None

    def loopback_arrival(self, seq):
        """Edge arrival time of the loop-back of ``seq`` [s], or None."""
        for arrival, s, _top in reversed(self._arrivals):
            if s == seq:
                return arrival
        return None

    def commands_since(self, seq, horizon, elapsed=0.0):
        """Commands acting from the measurement on, with the time each acts: a list of Command
        whose ``duration`` is that time [s] (the last one's may fall short of the horizon: the
        predictor extends it).

        Starts at ``seq`` (or the first kept command after it), skips ``elapsed`` [s] already
        spent, and stops once the durations cover ``horizon`` [s]. Empty when nothing is known.
        """
        i = bisect.bisect_left(self._seqs, int(seq))
        seqs = self._seqs[i:]
        out = []
        skip, total = max(0.0, float(elapsed)), 0.0
        for k, s in enumerate(seqs):
            c = self._cmds[s]
            last = k == len(seqs) - 1
            span = c.duration if last else max(0.0, self._cmds[seqs[k + 1]].stamp - c.stamp)
            if skip >= span and not last:
                skip -= span
                continue
            span = max(0.0, span - skip)
            skip = 0.0
            out.append(c._replace(duration=span))
            total += span
            if total >= horizon:
                break
        return out

    def inputs_since(self, seq, horizon, elapsed=0.0):
        """The predictor's ``inputs``: [(u, duration), ...] of :meth:`commands_since`."""
        return [(c.u, c.duration) for c in self.commands_since(seq, horizon, elapsed)]
