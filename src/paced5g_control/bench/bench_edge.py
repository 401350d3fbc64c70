"""Drones per 2-core edge: N edge graphs side by side, fed recorded odometry and loop-backs at real time.

For N = 1, 2, 3, ... (until a target fails, or the list given with --n): N roscores on free
ports, each with the real ``edge.launch`` (trajectory_generator, state_estimator, optimizer, mpc
and the edge udp_tunnel on its own UDP port with its own key), timing marks on
(``PACED5G_TRACE``, one directory per graph); one feeder process plays every drone's onboard
side through the tunnel's library endpoint (paced5g_sim/bench/edge_feeder.py: 100 Hz recorded
odometry, an inactive obstacle, each flown command looped back with its onboard stamp after
``--down`` + ``--up``); one observer per graph records the nodes' 1 Hz counters. After the
graphs solve and ``--settle`` seconds, a ``--window`` is measured: per drone the fallback share
(sent commands not health OPTIMAL; the feeder's received ones beside it), deadline misses,
per-hop p50 / p99 from the marks (paced5g_control.latency: n/a where a node writes none yet),
and the CPU of every process (% of one core, /proc), the edge stack (the five nodes and their
roslaunch) apart from its master (roscore, rosmaster, rosout) and from the bench's own feeder
and observer. Targets per drone (issue #16): fallback < 1 %, misses < 0.5 %, odometry-to-command
(edge tunnel odom_rx -> cmd_out) p50 <= 10 ms and p99 <= 20 ms, stack <= 35 % of a core; a
target that could not be measured is not met. Prints a table per N and "drones per 2-core edge: K".

    python src/paced5g_control/bench/bench_edge.py [--n 1,2,3] [--runs 3] [--window 20] [--settle 8]
        [--check] [--bag RUN/edge.bag] [--keep]

--runs R: every N R times (with --n, round after round over the list), judged on the medians.
--check: exit 1 unless N = 1, 2, 3 all meet every target (K >= 3). The recorded odometry is a
ROS-free closed-loop flight of the shipped reference (simulator plant), written once to
``.paced5g/bench_edge/odometry.npz`` (~15 s), or ``--bag``'s /uav/odometry. Needs a sourced
workspace with a warm solver cache; run it under ``flock /tmp/paced5g_flight.lock``. Every
process it starts is stopped at the end, on an error and on Ctrl-C / SIGTERM.
"""
import argparse
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import edge_targets as T
from edge_graph import Edge, cpu_seconds, start, stop, wait

from paced5g_control import latency

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
FEEDER = os.path.join(ROOT, "src", "paced5g_sim", "bench", "edge_feeder.py")
OBSERVER = os.path.join(HERE, "edge_observer.py")
FLUSH = 1.2                   # [s] > trace.FLUSH_PERIOD: the window's last marks are on disk


def read_jsonl(path):
    out = []
    try:
        with open(path) as f:
            for line in f:
                try:
                    out.append(json.loads(line))
                except ValueError:
                    continue          # a line being written
    except OSError:
        pass
    return out


def odometry_file(args, work):
    """The .npz the feeder plays: recorded once (closed loop) or from --bag."""
    if args.bag:
        tag = hashlib.sha1(os.path.abspath(args.bag).encode()).hexdigest()[:10]
        path = os.path.join(work, "odometry-bag-%s.npz" % tag)
        extra = ["--bag", args.bag]
    else:
        path, extra = os.path.join(work, "odometry.npz"), []
    if not os.path.exists(path):
        print("# recording the odometry to %s" % path, flush=True)
        subprocess.run([sys.executable, FEEDER, "record", "--out", path, "--up", str(args.up),
                        "--down", str(args.down)] + extra, check=True, stdin=subprocess.DEVNULL, timeout=600)
    return path


def _interrupt(*_):
    """SIGTERM as Ctrl-C: the finally blocks stop every process."""
    raise KeyboardInterrupt()


class Graphs:
    """N edge graphs, their observers and the one feeder; stopped by close() whatever happened."""

    def __init__(self, n, work, args, odometry):
        self.n, self.work, self.args = n, work, args
        self.edges, self.observers, self.feeder = [], [], None
        self.traces = [os.path.join(work, "d%d" % i, "trace") for i in range(n)]
        self.counters = [os.path.join(work, "d%d" % i, "counters.jsonl") for i in range(n)]
        self.feeder_out = os.path.join(work, "feeder.json")
        self.odometry = odometry

    def start(self):
        for i in range(self.n):
            e = Edge(os.path.join(self.work, "d%d" % i), env={"PACED5G_TRACE": self.traces[i]})
            self.edges.append(e)
            e.start_core()
            self.observers.append(start([sys.executable, OBSERVER, self.counters[i]], e.env,
                                        os.path.join(e.dir, "observer.log")))
            e.start_launch()
        argv = [sys.executable, FEEDER, "feed", "--odometry", self.odometry, "--out", self.feeder_out,
                "--up", str(self.args.up), "--down", str(self.args.down), "--duration", "900"]
        for e in self.edges:
            argv += ["--edge", str(e.tunnel_port), e.key_path]
        self.feeder = start(argv, dict(os.environ, PYTHONUNBUFFERED="1"), os.path.join(self.work, "feeder.log"))

    def solving(self):
        """Every graph's mpc has sent a command solved on a fresh state (health OPTIMAL)."""
        for path in self.counters:
            c = T.counters_at(read_jsonl(path), "mpc", float("inf"))
            if not c or c.get("health_optimal", 0) <= 0:
                return False
        return True

    def cpu(self):
        """Per drone {label: (pid, cpu s)}, and the bench's own processes."""
        per = []
        for e, obs in zip(self.edges, self.observers):
            procs = dict(e.processes(), observer=obs.pid)
            per.append({k: (pid, cpu_seconds(pid)) for k, pid in procs.items() if cpu_seconds(pid) is not None})
        feeder = {"feeder": (self.feeder.pid, cpu_seconds(self.feeder.pid))} if cpu_seconds(self.feeder.pid) else {}
        return per, feeder

    def stop_feeder(self):
        if self.feeder is not None:
            stop(self.feeder)
        got = None
        for _ in range(2):
            try:
                with open(self.feeder_out) as f:
                    got = json.load(f)
                break
            except (OSError, ValueError):
                time.sleep(0.5)
        return got

    def close(self):
        for p in [self.feeder] + self.observers:
            if p is not None:
                stop(p)
        for e in reversed(self.edges):
            e.close()

    def log_tail(self, lines=20):
        out = []
        for e in self.edges:
            try:
                with open(os.path.join(e.dir, "edge.log"), errors="replace") as f:
                    out.append("# %s/edge.log:\n" % e.dir + "".join(f.readlines()[-lines:]))
            except OSError:
                pass
        return "".join(out)


def measure(n, work, args, odometry):
    """One N: start, wait for solving, settle, measure the window; per drone result dicts."""
    g = Graphs(n, work, args, odometry)
    try:
        t_start = time.monotonic()
        g.start()
        if wait(g.solving, args.startup, 0.2) is None:
            raise RuntimeError("N = %d: not every graph solved within %.0f s\n%s" % (n, args.startup, g.log_tail()))
        print("# N = %d: solving after %.1f s; settling %.0f s, measuring %.0f s" % (
            n, time.monotonic() - t_start, args.settle, args.window), flush=True)
        time.sleep(args.settle)
        before, fb0 = g.cpu()
        t0 = time.monotonic()
        time.sleep(args.window)
        t1 = time.monotonic()
        after, fb1 = g.cpu()
        time.sleep(FLUSH)
        marks = [latency.load(d) for d in g.traces]
        fed = g.stop_feeder() or {"drones": [{} for _ in range(n)]}
        feeder_cpu = T.cpu_percent(fb0, fb1, t1 - t0).get("feeder")
        results = []
        for i in range(n):
            delta = T.window_counters(read_jsonl(g.counters[i]), t0, t1)
            steps, fallback, miss, causes = T.mpc_shares(delta)
            cpu = T.cpu_percent(before[i], after[i], t1 - t0)
            observer = cpu.pop("observer", None)
            _, received = T.received_fallback(fed["drones"][i].get("commands", []) if i < len(fed["drones"]) else [],
                                              t0, t1)
            marked, hops = latency.join(marks[i], t0, t1)
            odometries, odom_hops = latency.join_odometry(marks[i], t0, t1)
            e2e = hops[latency.END_TO_END]
            results.append({"steps": steps, "fallback_share": fallback, "miss_share": miss, "causes": causes,
                            "received_fallback": received, "e2e_p50": e2e.p50, "e2e_p99": e2e.p99, "hops": hops,
                            "marked_steps": marked, "odom_hops": odom_hops, "marked_odometries": odometries, "cpu": cpu, "stack_cpu": T.group_cpu(cpu, T.STACK),
                            "master_cpu": T.group_cpu(cpu, T.MASTER), "observer_cpu": observer,
                            "feeder_cpu": None if feeder_cpu is None else feeder_cpu / n})
        return results, fed.get("late_ticks")
    finally:
        g.close()


def medians(runs):
    """Per drone, the median of its results over the runs of one N."""
    return [T.median_result([r[i] for r in runs]) for i in range(len(runs[0]))]


def report(n, results, late_ticks):
    lines = T.summary_table(n, results)
    lines += T.hop_table(results, latency.HOP_NAMES)
    lines += T.hop_table(results, latency.ODOMETRY_HOPS, "odom_hops", "per odometry")
    lines += T.cpu_table(results)
    lines.append(T.causes_line(results))
    lines.append("bench overhead per drone: feeder %s %%%s, observer %s" % (
        T._f(results[0].get("feeder_cpu"), 1, "%.1f"),
        "" if late_ticks is None else " (its 10 ms ticks more than a period late: %d)" % late_ticks,
        ", ".join(T._f(r.get("observer_cpu"), 1, "%.1f") for r in results) + " %"))
    print("\n".join(lines) + "\n", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="", help="comma-separated N to run, each whatever the last gave "
                                            "(default: 1, 2, ... until a target fails)")
    ap.add_argument("--max-n", type=int, default=6)
    ap.add_argument("--window", type=float, default=20.0, help="measured [s] per N")
    ap.add_argument("--settle", type=float, default=8.0, help="after every graph solves, before the window [s]")
    ap.add_argument("--startup", type=float, default=120.0, help="at most, until every graph solves [s]")
    ap.add_argument("--max-time", type=float, default=1200.0, help="no new N after this long [s]")
    ap.add_argument("--up", type=float, default=0.015, help="stand-in uplink delay (odometry, loop-back) [s]")
    ap.add_argument("--down", type=float, default=0.015, help="stand-in downlink delay (command) [s]")
    ap.add_argument("--bag", help="play this mission edge.bag's /uav/odometry instead of the closed-loop flight")
    ap.add_argument("--work", default=os.path.join(ROOT, ".paced5g", "bench_edge"))
    ap.add_argument("--keep", action="store_true", help="keep every run's logs, traces and counters in --work")
    ap.add_argument("--runs", type=int, default=1, help="runs per N; the verdict is on the medians (with --n the "
                                                          "runs go round the list, so drift hits every N alike)")
    ap.add_argument("--check", action="store_true", help="exit 1 unless N = 1, 2, 3 meet every target")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return run(args)
    except KeyboardInterrupt:
        print("# interrupted: every process this bench started is stopped", flush=True)
        return 130


def run(args):
    os.makedirs(args.work, exist_ok=True)
    odometry = odometry_file(args, args.work)
    fixed = [int(x) for x in args.n.split(",") if x.strip()]
    print("# bench_edge: %s, load average %s, %d CPUs, window %.0f s, link stand-in %.0f ms down + %.0f ms up" % (
        platform.node(), " ".join("%.2f" % a for a in os.getloadavg()), os.cpu_count(), args.window,
        args.down * 1e3, args.up * 1e3), flush=True)
    each, t_begin = {}, time.monotonic()      # N -> [per-drone results of one run]
    runs = tempfile.mkdtemp(prefix="run-", dir=args.work)
    # with --n: round after round over the list; else N = 1, 2, ... each --runs times, until one misses
    plan = ([n for _ in range(args.runs) for n in fixed] if fixed else
            (n for n in range(1, args.max_n + 1) for _ in range(args.runs)))
    try:
        for n in plan:
            if time.monotonic() - t_begin > args.max_time:
                print("# --max-time reached: N = %d not run" % n, flush=True)
                break
            r = len(each.setdefault(n, []))
            try:
                results, late = measure(n, os.path.join(runs, "N%d-r%d" % (n, r + 1)), args, odometry)
            except RuntimeError as e:     # a graph that never solved: this N is not met (nothing measured)
                print("# %s" % e, flush=True)
                results, late = [{} for _ in range(n)], None
            each[n].append(results)
            print("# N = %d, run %d of %d" % (n, r + 1, args.runs), flush=True)
            report(n, results, late)
            if not fixed and len(each[n]) == args.runs and not all(T.met(x) for x in medians(each[n])):
                break
    finally:
        if not args.keep:
            shutil.rmtree(runs, ignore_errors=True)
        else:
            print("# logs, traces and counters kept in %s" % runs, flush=True)
    by_n = {n: medians(rs) for n, rs in each.items()}
    if args.runs > 1:
        for n, results in sorted(by_n.items()):
            print("# N = %d, medians over %d runs" % (n, len(each[n])), flush=True)
            report(n, results, None)
    k = T.drones_per_edge(by_n)
    print("drones per 2-core edge: %d   (%s)" % (k, ", ".join(
        "N=%d %s" % (n, "met" if all(T.met(r) for r in rs) else "missed") for n, rs in sorted(by_n.items()))),
        flush=True)
    return 1 if args.check and k < 3 else 0


if __name__ == "__main__":
    sys.exit(main())
