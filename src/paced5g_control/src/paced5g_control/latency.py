"""Per-hop latencies of the edge's real-time path, joined from timing marks (ROS-free).

The edge nodes write timing marks (``paced5g_msgs.trace``; docs/interfaces.md, "Timing marks")
when ``PACED5G_TRACE`` names a directory: one file per process, lines ``event,key,value,t``. This
module joins them per command: the mpc's ``step`` mark has the command as key and the odometry
behind its state as value, which links the odometry chain (tunnel receive -> estimator -> mpc)
to the command chain (step -> optimizer -> publish -> tunnel out). Used by bench_edge.py and by
the mission report, so both print the same hops.

A mark that is missing (a node not marked yet, a dropped or superseded message, a fallback step
without a call) never fails the join: that hop of that command is None, and a hop without any
sample is reported as n/a with its count. When one (node, event, key) is marked more than once
(the uav and obstacle odometry carry the same stamp; a respawned node repeats a key) the
earliest mark counts: it is the first message of that key through that point.
"""
import collections
import glob
import math
import os

import numpy as np

from paced5g_msgs import trace

# name, (node, event) it starts at, (node, event) it ends at, which key ("odom" or "cmd") each
# end is looked up with; in the order a message travels.
END_TO_END = "end_to_end"
HOPS = (
    ("tunnel_rx_publish", ("udp_tunnel", "odom_rx", "odom"), ("udp_tunnel", "odom_pub", "odom")),
    ("to_estimator", ("udp_tunnel", "odom_pub", "odom"), ("state_estimator", "odom_cb", "odom")),
    ("prediction", ("state_estimator", "odom_cb", "odom"), ("state_estimator", "predicted", "odom")),
    ("estimator_publish", ("state_estimator", "predicted", "odom"), ("state_estimator", "published", "odom")),
    ("to_mpc", ("state_estimator", "published", "odom"), ("mpc", "state_cb", "odom")),
    ("wait_for_step", ("mpc", "state_cb", "odom"), ("mpc", "step", "cmd")),
    ("alignment", ("mpc", "step", "cmd"), ("mpc", "prepared", "cmd")),
    ("request_building", ("mpc", "prepared", "cmd"), ("mpc", "request", "cmd")),
    ("service_round_trip", ("mpc", "request", "cmd"), ("mpc", "answer", "cmd")),
    ("solver", ("optimizer", "solve_in", "cmd"), ("optimizer", "solve_out", "cmd")),
    ("mpc_publish", ("mpc", "answer", "cmd"), ("mpc", "published", "cmd")),
    ("to_tunnel", ("mpc", "published", "cmd"), ("udp_tunnel", "cmd_in", "cmd")),
    ("tunnel_out", ("udp_tunnel", "cmd_in", "cmd"), ("udp_tunnel", "cmd_out", "cmd")),
    ("end_to_end", ("udp_tunnel", "odom_rx", "odom"), ("udp_tunnel", "cmd_out", "cmd")),
)
# hops that are one hop minus another of the same command (listed after the later of the two):
# the service call's share outside the solver (TCP, genpy, the optimizer's conversions), and the
# edge's own processing: end to end without the time the state waited for the 30 Hz step (that
# wait is the odometry's phase against the step grid, and beyond the step's wait_for_state window
# a gap in the odometry's arrival: the link's doing, see :func:`arrival_gaps`)
DERIVED = (("service_transport", "service_round_trip", "solver"),
           ("edge_processing", END_TO_END, "wait_for_step"))
_ORDER = [h[0] for h in HOPS]
HOP_NAMES = tuple(n for h in HOPS for n in (h[0],) + tuple(
    d[0] for d in DERIVED if max(_ORDER.index(d[1]), _ORDER.index(d[2])) == _ORDER.index(h[0])))
# the hops within the odometry's chain (both ends keyed by the odometry): also measurable for every
# odometry, not only those a command used (the estimator handles each 100 Hz one)
ODOMETRY_HOPS = tuple(h[0] for h in HOPS if h[1][2] == h[2][2] == "odom")

HopStats = collections.namedtuple("HopStats", "count p50 p99 mean")
HopStats.__doc__ = "Samples of one hop (count) and their median, 99th percentile and mean [s]; None without samples."


class Marks:
    """The marks of one graph: (node, event) -> {key: (t, value)}, earliest mark per key."""

    def __init__(self):
        self.by_event = {}

    def add(self, node, event, key, value, t):
        table = self.by_event.setdefault((node, event), {})
        old = table.get(key)
        if old is None or t < old[0]:
            table[key] = (t, value)

    def get(self, node, event, key):
        """(t, value) of a mark, or None."""
        return self.by_event.get((node, event), {}).get(key)

    def count(self, node, event):
        return len(self.by_event.get((node, event), ()))


def node_of(path):
    """The node name of a trace file ``<node>-<pid>.csv``."""
    base = os.path.basename(path)
    stem = base[:-4] if base.endswith(".csv") else base
    name, sep, pid = stem.rpartition("-")
    return name if sep and pid.isdigit() else stem


def load(directory):
    """Every ``*.csv`` trace file of one graph's trace directory, as Marks."""
    marks = Marks()
    for path in sorted(glob.glob(os.path.join(directory, "*.csv"))):
        node = node_of(path)
        for event, key, value, t in trace.read(path):
            marks.add(node, event, key, value, t)
    return marks


def from_rows(rows):
    """Marks from (node, event, key, value, t) tuples (tests, or marks read elsewhere)."""
    marks = Marks()
    for node, event, key, value, t in rows:
        marks.add(node, event, key, value, t)
    return marks


def commands(marks, t_from=-math.inf, t_to=math.inf):
    """One dict per mpc step marked in [t_from, t_to] (monotonic s), in time order:
    ``cmd`` and ``odom`` (its keys; odom 0: the step had no state) and every hop name -> [s] or None."""
    steps = marks.by_event.get(("mpc", "step"), {})
    out = []
    for cmd, (t, odom) in sorted(steps.items(), key=lambda kv: kv[1][0]):
        if not t_from <= t <= t_to:
            continue
        keys = {"cmd": cmd, "odom": odom or None}
        row = {"cmd": cmd, "odom": odom, "t": t}
        for name, (n0, e0, k0), (n1, e1, k1) in HOPS:
            a = marks.get(n0, e0, keys[k0]) if keys[k0] is not None else None
            b = marks.get(n1, e1, keys[k1]) if keys[k1] is not None else None
            row[name] = (b[0] - a[0]) if a is not None and b is not None else None
        for name, whole, part in DERIVED:
            row[name] = None if row[whole] is None or row[part] is None else row[whole] - row[part]
        out.append(row)
    return out


def odometries(marks, t_from=-math.inf, t_to=math.inf):
    """One dict per odometry key marked anywhere in its chain, its earliest mark ``t`` in
    [t_from, t_to], in time order: ``odom`` and every hop of :data:`ODOMETRY_HOPS` -> [s] or None."""
    hops = [h for h in HOPS if h[0] in ODOMETRY_HOPS]
    ends = sorted({(n, e) for _, a, b in hops for n, e, _ in (a, b)})
    first = {}
    for node, event in ends:
        for key, (t, _) in marks.by_event.get((node, event), {}).items():
            if key and (key not in first or t < first[key]):
                first[key] = t
    out = []
    for key, t in sorted(first.items(), key=lambda kv: kv[1]):
        if not t_from <= t <= t_to:
            continue
        row = {"odom": key, "t": t}
        for name, (n0, e0, _), (n1, e1, _) in hops:
            a, b = marks.get(n0, e0, key), marks.get(n1, e1, key)
            row[name] = (b[0] - a[0]) if a is not None and b is not None else None
        out.append(row)
    return out


def stats(values):
    """HopStats of a list of durations [s] (None entries skipped)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return HopStats(0, None, None, None)
    return HopStats(int(v.size), float(np.percentile(v, 50)), float(np.percentile(v, 99)), float(v.mean()))


def summarize(rows, names=HOP_NAMES):
    """Hop name -> HopStats over the rows of :func:`commands` (or :func:`odometries` with
    ``names=ODOMETRY_HOPS``), in path order."""
    return collections.OrderedDict((name, stats([r[name] for r in rows])) for name in names)


def _marks(source):
    return load(source) if isinstance(source, str) else source


def join(source, t_from=-math.inf, t_to=math.inf):
    """(number of steps, hop -> HopStats) of one graph's marks (Marks, or its trace directory)."""
    rows = commands(_marks(source), t_from, t_to)
    return len(rows), summarize(rows)


def join_odometry(source, t_from=-math.inf, t_to=math.inf):
    """(number of odometries, hop -> HopStats) over every odometry of the window, for the hops
    of :data:`ODOMETRY_HOPS` (Marks, or the trace directory)."""
    rows = odometries(_marks(source), t_from, t_to)
    return len(rows), summarize(rows, ODOMETRY_HOPS)


def arrival_gaps(source, t_from=-math.inf, t_to=math.inf):
    """HopStats of the gaps between successive odometries arriving at the edge tunnel (odom_rx
    of distinct keys, in [t_from, t_to]): at 100 Hz 10 ms; what the link adds to that is what a
    step can wait for beyond its window."""
    table = _marks(source).by_event.get(("udp_tunnel", "odom_rx"), {})
    t = np.sort([v[0] for k, v in table.items() if k and t_from <= v[0] <= t_to])
    return stats(list(np.diff(t))) if t.size > 1 else stats([])


def _ms(v):
    return "n/a" if v is None else "%.2f" % (v * 1e3)


def format_table(summary, steps=None):
    """Lines of a table: hop, p50 / p99 / mean [ms] and the sample count (n/a where none)."""
    head = "%-20s %8s %8s %8s %7s" % ("hop", "p50 ms", "p99 ms", "mean ms", "n")
    lines = [head + ("" if steps is None else "  (of %d steps)" % steps)]
    for name, s in summary.items():
        lines.append("%-20s %8s %8s %8s %7d" % (name, _ms(s.p50), _ms(s.p99), _ms(s.mean), s.count))
    return lines
