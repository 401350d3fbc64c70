"""bench_edge.py's judging and tables, on plain numbers (no ROS, no processes: unit-tested).

Per drone: the mpc's counters over the measured window (deltas of its cumulative 1 Hz
``diagnostics``), the feeder's received commands, the latency join of the graph's timing marks
and the CPU of its processes. A target that could not be measured (no marks yet, no counters)
is not met: the verdict never counts a drone it could not check.
"""
import collections
import statistics

from paced5g_control.latency import HopStats
from paced5g_msgs.modes import HEALTH_OPTIMAL, SOLVED_MODES

# issue #16, per drone: (name, key of the drone's result, limit, strict "<" (else "<="), unit scale, unit)
TARGETS = (
    ("fallback steps", "fallback_share", 0.01, True, 100.0, "%"),
    ("deadline misses", "miss_share", 0.005, True, 100.0, "%"),
    ("odom->cmd p50", "e2e_p50", 0.010, False, 1e3, "ms"),
    ("odom->cmd p99", "e2e_p99", 0.020, False, 1e3, "ms"),
    ("edge stack CPU", "stack_cpu", 35.0, False, 1.0, "% core"),
)
STACK = ("trajectory_generator", "state_estimator", "optimizer", "mpc", "udp_tunnel", "roslaunch")
MASTER = ("roscore", "rosmaster", "rosout")
CAUSES = (("timeout", ("optimizer_timeout",)), ("busy", ("optimizer_busy",)), ("stale", ("state_stale",)),
          ("failure", ("optimizer_failure", "optimizer_unsolved")))

Judged = collections.namedtuple("Judged", "name value limit ok text")


def counters_at(lines, status, t):
    """The counters of ``status`` in the newest observer line at or before ``t`` (else the first
    after it, the graph's first report), or None. ``lines``: dicts {"t", "status": {name: {..}}}."""
    best = after = None
    for ln in lines:
        c = ln.get("status", {}).get(status)
        if c is None:
            continue
        if ln["t"] <= t:
            best = c
        elif after is None:
            after = c
    return best if best is not None else after


def window_counters(lines, t0, t1, status="mpc"):
    """{counter: increase} of ``status`` between the reports nearest ``t0`` and ``t1``, or None."""
    a, b = counters_at(lines, status, t0), counters_at(lines, status, t1)
    if a is None or b is None:
        return None
    return {k: v - a.get(k, 0) for k, v in b.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def mpc_shares(delta):
    """(steps, fallback share, deadline-miss share, causes) from the mpc's counter increases.
    A fallback is a sent command that is not health OPTIMAL (solved this step on a fresh state:
    the mission report's definition); shares are None without steps."""
    if not delta:
        return 0, None, None, {}
    steps, sent = delta.get("steps", 0), delta.get("sent", 0)
    fallback = (sent - delta.get("health_optimal", 0)) / float(sent) if sent > 0 else None
    miss = delta.get("deadline_missed", 0) / float(steps) if steps > 0 else None
    causes = collections.OrderedDict((c, sum(delta.get(k, 0) for k in keys)) for c, keys in CAUSES)
    return steps, fallback, miss, causes


def received_fallback(commands, t0, t1):
    """(commands, fallback share) of the commands the feeder got in [t0, t1] (arrival, mode, health)."""
    sel = [(m, h) for t, m, h in commands if t0 <= t <= t1]
    if not sel:
        return 0, None
    fb = sum(1 for m, h in sel if m not in SOLVED_MODES or h != HEALTH_OPTIMAL)
    return len(sel), fb / float(len(sel))


def cpu_percent(before, after, seconds):
    """{label: % of one core} from {label: (pid, cpu s)} at the window's ends; a process that was
    replaced (respawned: another pid) or is gone is None."""
    out = collections.OrderedDict()
    for label, (pid, cpu) in before.items():
        b = after.get(label)
        out[label] = None if b is None or b[0] != pid or seconds <= 0 else 100.0 * (b[1] - cpu) / seconds
    return out


def group_cpu(cpu, labels):
    """Sum of the known ones of ``labels``; None if any of them is unknown (respawned) or none is there."""
    vals = [cpu[k] for k in labels if k in cpu]
    if not vals or any(v is None for v in vals):
        return None
    return sum(vals)


def _median(values):
    v = [x for x in values if x is not None]
    return statistics.median(v) if v else None


def _union(dicts):
    """The keys of all ``dicts``, in the order first seen."""
    return list(collections.OrderedDict((k, None) for d in dicts for k in d))


def median_result(runs):
    """One drone's result over several runs of the same N: the median of every number (of the
    runs that have it; None if none has), hops by their median p50 / p99 / mean with the counts
    summed, CPU per process by its median, fallback causes summed."""
    out = {}
    for key in _union(runs):
        vals = [r.get(key) for r in runs]
        if key in ("hops", "odom_hops"):
            hops = [h for h in vals if h]          # a run that measured nothing has none
            out[key] = collections.OrderedDict(
                (n, HopStats(sum(h[n].count for h in hops if n in h), *(
                    _median([h[n][i] for h in hops if n in h and h[n].count]) for i in (1, 2, 3))))
                for n in _union(hops))
        elif key == "cpu":
            out[key] = collections.OrderedDict((k, _median([(c or {}).get(k) for c in vals]))
                                               for k in _union([c for c in vals if c]))
        elif key == "causes":
            out[key] = collections.OrderedDict((c, sum((v or {}).get(c, 0) for v in vals)) for c, _ in CAUSES)
        elif key == "steps":
            out[key] = sum(v or 0 for v in vals)
        else:
            out[key] = _median([v for v in vals if isinstance(v, (int, float))])
    out["runs"] = len(runs)
    out["unmeasured_runs"] = sum(1 for r in runs if not r)
    return out


def judge(result):
    """[Judged] of one drone's result dict (keys of TARGETS); a median over runs of which one
    measured nothing (its graphs never solved) is not met either."""
    out = []
    if result.get("unmeasured_runs"):
        out.append(Judged("every run measured", result["unmeasured_runs"], 0, False,
                          "%d run(s) without a measurement" % result["unmeasured_runs"]))
    for name, key, limit, strict, scale, unit in TARGETS:
        v = result.get(key)
        if v is None:
            out.append(Judged(name, None, limit, False, "n/a"))
            continue
        ok = v < limit if strict else v <= limit
        out.append(Judged(name, v, limit, ok, "%.2f %s" % (v * scale, unit)))
    return out


def met(result):
    return all(j.ok for j in judge(result))


def drones_per_edge(by_n):
    """K: the largest N such that every N' <= N that ran had all its drones meet every target
    (0 if N = 1 failed or did not run)."""
    k = 0
    for n in sorted(by_n):
        if n != k + 1 or not all(met(r) for r in by_n[n]):
            break
        k = n
    return k


def _f(v, scale=1.0, fmt="%.2f"):
    return "n/a" if v is None else fmt % (v * scale)


def summary_table(n, results):
    """Lines: one row per drone of N side by side, the targets' values and whether all are met."""
    limits = "  ".join("%s %s %s" % (name, "<" if strict else "<=", _f(limit, scale, "%g") + unit)
                       for name, _, limit, strict, scale, unit in TARGETS)
    lines = ["N = %d   targets per drone: %s" % (n, limits),
             "%-6s %6s %9s %9s %9s %8s %8s %8s %8s %9s  %s" % (
                 "drone", "steps", "fallback%", "(recv)%", "misses%", "p50 ms", "p99 ms", "stack%", "master%",
                 "feeder%", "targets")]
    for i, r in enumerate(results):
        failed = [j.name for j in judge(r) if not j.ok]
        lines.append("%-6s %6d %9s %9s %9s %8s %8s %8s %8s %9s  %s" % (
            "d%d" % i, r.get("steps", 0), _f(r.get("fallback_share"), 100), _f(r.get("received_fallback"), 100),
            _f(r.get("miss_share"), 100), _f(r.get("e2e_p50"), 1e3), _f(r.get("e2e_p99"), 1e3),
            _f(r.get("stack_cpu"), 1, "%.1f"), _f(r.get("master_cpu"), 1, "%.1f"),
            _f(r.get("feeder_cpu"), 1, "%.1f"), "met" if not failed else "MISSED: " + ", ".join(failed)))
    return lines


def hop_table(results, hop_names, key="hops", title="per command"):
    """Lines: p50 / p99 [ms] of every hop (rows) for every drone (columns), n/a without marks;
    ``key``: the results' entry ({hop: HopStats})."""
    lines = ["%-20s " % ("%s p50/p99 ms" % title) + " ".join("%16s" % ("d%d (n)" % i) for i in range(len(results)))]
    for name in hop_names:
        cells = []
        for r in results:
            h = (r.get(key) or {}).get(name)
            if h is None or h.count == 0:
                cells.append("%16s" % "n/a (0)")
            else:
                cells.append("%16s" % ("%.1f/%.1f (%d)" % (h.p50 * 1e3, h.p99 * 1e3, h.count)))
        lines.append("%-20s " % name + " ".join(cells))
    return lines


def cpu_table(results):
    """Lines: % of one core per process (rows) for every drone (columns); 'respawned' when unknown."""
    labels = [k for k in STACK + MASTER if any(k in (r.get("cpu") or {}) for r in results)]
    lines = ["%-20s " % "CPU % of a core" + " ".join("%8s" % ("d%d" % i) for i in range(len(results)))]
    for k in labels:
        cells = []
        for r in results:
            c = (r.get("cpu") or {})
            cells.append("%8s" % ("-" if k not in c else ("respawn" if c[k] is None else "%.1f" % c[k])))
        lines.append("%-20s " % k + " ".join(cells))
    return lines


def causes_line(results):
    return "fallback causes (mpc counters): " + "; ".join(
        "d%d %s" % (i, ", ".join("%s %d" % kv for kv in (r.get("causes") or {}).items()) or "n/a")
        for i, r in enumerate(results))
