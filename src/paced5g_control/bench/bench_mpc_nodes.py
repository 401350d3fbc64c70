#!/usr/bin/env python3
"""The mpc and optimizer nodes alone: their CPU, solve times, fallbacks and garbage collections.

A private roscore, the shipped parameters (model, nmpc, mpc, optimizer) and one of the
`realtime` settings per variant; a feeder in this process publishes what the state estimator
and the trajectory generator would: 100 Hz uav/ and obstacles/predicted_state (the fast circle,
2 mm noise; no obstacle track) and the 30 Hz reference. After the first 30 commands the
nodes' CPU (/proc, utime + stime) and their `diagnostics` counters are read over `--seconds`;
each variant runs `--runs` times, alternating, and the table gives medians.

  python src/paced5g_control/bench/bench_mpc_nodes.py [--runs 3] [--seconds 15] [--load]
      [--variants off,on] [--tree DIR] [--set /mpc/time_budget=0.0018 ...]

Variants: `on` = src/paced5g_msgs/config/realtime.yaml (SCHED_FIFO where permitted, gc.freeze),
`off` = priority 0, no freeze, Python's gen-0 threshold (700). `--tree DIR` runs the nodes of
another checkout (e.g. `git archive HEAD | tar -x -C DIR`) as the variant `tree` (its own realtime
handling, if any). `--load` runs one busy loop at normal priority beside them (a core's worth of
unrelated load). `--set NAME=VALUE` sets a parameter after the files (a time budget below the
round trip makes every answer late: the late-answer path in a real graph). Needs the machine: run it under `flock /tmp/paced5g_flight.lock`.
"""
import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
CONFIG = os.path.join(ROOT, "src", "paced5g_control", "config")
REALTIME = os.path.join(ROOT, "src", "paced5g_msgs", "config", "realtime.yaml")
OFF = "realtime:\n  priority: 0\n  gc_freeze: false\n  gc_threshold: 700\n"
GC_KEYS = ("gc_gen0", "gc_gen1", "gc_gen2", "gc_time_ms")
START_TIMEOUT = 120.0   # [s] for the first 30 commands (a solver compile on a cold cache)


def cpu_seconds(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Feeder:
    """What the mpc subscribes to, and what it and the optimizer publish, in this process."""

    def __init__(self):
        import rospy
        from diagnostic_msgs.msg import DiagnosticArray

        from paced5g_control.config_files import shipped
        from paced5g_control.trajectory import make_shape
        from paced5g_msgs.msg import (
            ControlStamped,
            MpcDiagnostics,
            PredictedObstacles,
            PredictedState,
            ReferenceHorizon,
        )
        from paced5g_msgs.ros_diagnostics import status_values

        self.rospy, self.PredictedState, self.ReferenceHorizon = rospy, PredictedState, ReferenceHorizon
        self.PredictedObstacles = PredictedObstacles
        cfg = shipped()
        self.Ts, self.N = cfg.nmpc.Ts, cfg.nmpc.horizon
        self.shape = make_shape({"shape": "fast_circle"})
        self.pub_uav = rospy.Publisher("uav/predicted_state", PredictedState, queue_size=1, tcp_nodelay=True)
        self.pub_obstacle = rospy.Publisher("obstacles/predicted_state", PredictedObstacles, queue_size=1,
                                            tcp_nodelay=True)
        self.pub_ref = rospy.Publisher("reference", ReferenceHorizon, queue_size=1, tcp_nodelay=True)
        self.diags, self.cmds, self.counters = [], [], {}
        rospy.Subscriber("mpc/diagnostics", MpcDiagnostics, lambda m: self.diags.append(
            (m.mode, m.health, m.status, m.solve_time, m.deadline_missed)))
        rospy.Subscriber("cmd_stamped", ControlStamped, lambda m: self.cmds.append(m.seq))
        rospy.Subscriber("diagnostics", DiagnosticArray, lambda m: self.counters.update(
            (s.name, status_values(s)) for s in m.status))
        self.rng = np.random.default_rng(1)

    def publish(self, k, t0):
        from paced5g_msgs.msg import ReferencePoint

        rospy = self.rospy
        t = rospy.get_time()
        stamp = rospy.Time.from_sec(t)
        p, v, _ = self.shape(t - t0)
        m = self.PredictedState()
        m.header.stamp, m.header.frame_id = stamp, "world"
        m.measurement_stamp, m.measurement_received = rospy.Time.from_sec(t - 0.03), rospy.Time.from_sec(t - 0.001)
        m.tau, m.active, m.predictor, m.disturbance_state = 0.06, True, "rollout", "active"
        m.position.x, m.position.y, m.position.z = p + self.rng.normal(0.0, 0.002, 3)
        m.velocity.x, m.velocity.y, m.velocity.z = v
        self.pub_uav.publish(m)
        o = self.PredictedObstacles()   # the estimator's message with no track: no obstacle
        o.header.stamp, o.header.frame_id = stamp, "world"
        self.pub_obstacle.publish(o)
        if k % 3 == 0:
            r = self.ReferenceHorizon()
            r.header.stamp, r.header.frame_id, r.dt, r.shape = stamp, "world", self.Ts, "fast_circle"
            for j in range(self.N + 12):
                pj, vj, aj = self.shape(t - t0 + j * self.Ts)
                q = ReferencePoint()
                q.position.x, q.position.y, q.position.z = pj
                q.velocity.x, q.velocity.y, q.velocity.z = vj
                q.acceleration.x, q.acceleration.y, q.acceleration.z = aj
                r.points.append(q)
            self.pub_ref.publish(r)


def one_run(variant, seconds, port, tree, load, settings=()):
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1")
    env.pop("PACED5G_TRACE", None)
    nodes = os.path.join(tree or ROOT, "src", "paced5g_control", "nodes")
    if tree:   # the other checkout's modules, this workspace's compiled solvers
        env["PYTHONPATH"] = os.path.join(tree, "src", "paced5g_control", "src") + os.pathsep + env.get("PYTHONPATH", "")
        env.setdefault("PACED5G_SOLVER_CACHE", os.path.join(ROOT, ".paced5g", "solver_cache"))
    procs = []

    def start(cmd):
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        procs.append(p)
        return p

    try:
        start(["rosmaster", "--core", "-p", str(port)])
        os.environ.update(ROS_MASTER_URI=env["ROS_MASTER_URI"], ROS_IP="127.0.0.1")
        rt = REALTIME
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
            f.write(OFF)
        if variant == "off":
            rt = f.name
        deadline = time.monotonic() + 10.0
        files = [os.path.join(CONFIG, n) for n in ("model.yaml", "nmpc.yaml", "mpc.yaml", "optimizer.yaml")] + [rt]
        for path in files:
            while subprocess.call(["rosparam", "load", path], env=env, stderr=subprocess.DEVNULL) != 0:
                if time.monotonic() > deadline:
                    raise SystemExit("bench_mpc_nodes: no master on port %d" % port)
                time.sleep(0.2)
        os.unlink(f.name)
        for setting in settings:
            name, value = setting.split("=", 1)
            subprocess.check_call(["rosparam", "set", name, value], env=env)
        opt = start([sys.executable, os.path.join(nodes, "optimizer")])
        mpc = start([sys.executable, os.path.join(nodes, "mpc")])
        if load:
            start([sys.executable, "-c", "while True: pass"])
        import rospy

        rospy.init_node("bench_feeder", disable_signals=True)   # one run per process (--one)
        feed = Feeder()
        t0 = time.monotonic()
        k, window, end = 0, None, None
        while end is None or time.monotonic() < end:
            now = time.monotonic()
            if window is None and len(feed.cmds) > 30:
                window = (now, cpu_seconds(mpc.pid), cpu_seconds(opt.pid), len(feed.diags), dict(feed.counters))
                end = now + seconds
            if window is None and now - t0 > START_TIMEOUT:
                raise SystemExit("bench_mpc_nodes: no commands within %.0f s" % START_TIMEOUT)
            feed.publish(k, t0)
            k += 1
            time.sleep(max(0.0, t0 + k * 0.01 - time.monotonic()))
        dt = time.monotonic() - window[0]
        row = {"mpc": 100 * (cpu_seconds(mpc.pid) - window[1]) / dt, "optimizer": 100 * (cpu_seconds(opt.pid) - window[2]) / dt}
        steps = feed.diags[window[3]:]
        fb = [d for d in steps if d[0] not in (0, 3) or d[1] != 0]
        solve = np.array([d[3] for d in steps if d[0] in (0, 3)]) * 1e3
        row.update(steps=len(steps), fallback=len(fb), misses=sum(d[4] for d in steps),
                   causes=dict(collections.Counter(d[2].split(" ")[0].rstrip(":") for d in fb)),
                   solve_p50=np.percentile(solve, 50) if solve.size else np.nan,
                   solve_p99=np.percentile(solve, 99) if solve.size else np.nan)
        for node in ("mpc", "optimizer"):
            before, after = window[4].get(node, {}), feed.counters.get(node, {})
            for key in GC_KEYS:
                row["%s_%s" % (node, key)] = after[key] - before.get(key, 0) if key in after else None
            row["%s_rt" % node] = after.get("realtime_threads")
        return row
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in reversed(procs):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


COLUMNS = [("mpc CPU %", "mpc", "%.1f"), ("optimizer CPU %", "optimizer", "%.1f"), ("solve p50 ms", "solve_p50", "%.2f"),
           ("solve p99 ms", "solve_p99", "%.2f"), ("steps", "steps", "%d"), ("fallback", "fallback", "%d"),
           ("misses", "misses", "%d"), ("mpc gc gen0/1/2", None, None), ("mpc gc ms", "mpc_gc_time_ms", "%.1f"),
           ("optimizer gc gen0/1/2", None, None), ("optimizer gc ms", "optimizer_gc_time_ms", "%.1f"),
           ("FIFO threads mpc/opt", None, None)]


def _median(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None and not np.isnan(r[key])]
    return float(np.median(vals)) if vals else np.nan


def _cell(rows, key, fmt):
    v = _median(rows, key)
    return "-" if np.isnan(v) else fmt % v


def table(results, seconds, load):
    head = [c[0] for c in COLUMNS]
    lines = ["| variant | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for variant, rows in results.items():
        cells = []
        for title, key, fmt in COLUMNS:
            if key is not None:
                cells.append(_cell(rows, key, fmt))
            elif title.startswith("FIFO"):
                cells.append("%s/%s" % (_cell(rows, "mpc_rt", "%d"), _cell(rows, "optimizer_rt", "%d")))
            else:
                node = title.split()[0]
                cells.append("/".join(_cell(rows, "%s_gc_gen%d" % (node, g), "%d") for g in range(3)))
        lines.append("| %s | %s |" % (variant, " | ".join(cells)))
    causes = {v: sum((collections.Counter(r["causes"]) for r in rows), collections.Counter()) for v, rows in results.items()}
    lines.append("")
    lines.append("Medians of %d run(s) of %.0f s each%s; fallback causes summed: %s" % (
        len(next(iter(results.values()))), seconds, ", one busy loop beside them" if load else "",
        "; ".join("%s %s" % (v, dict(c) or "none") for v, c in causes.items())))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--variants", default="off,on")
    ap.add_argument("--tree", default="", help="also run the nodes of this checkout (variant 'tree')")
    ap.add_argument("--load", action="store_true", help="one busy loop at normal priority beside the nodes")
    ap.add_argument("--port", type=int, default=11441)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a parameter after the files")
    ap.add_argument("--one", help=argparse.SUPPRESS)   # internal: one run of this variant, a JSON row out
    args = ap.parse_args(argv)
    if args.one:
        row = one_run(args.one, args.seconds, args.port, args.tree if args.one == "tree" else "", args.load, args.set)
        print("ROW " + json.dumps(row, default=float))
        return 0
    variants = [v for v in args.variants.split(",") if v] + (["tree"] if args.tree else [])
    results = collections.OrderedDict((v, []) for v in variants)
    for run in range(args.runs):
        for i, v in enumerate(variants):
            cmd = [sys.executable, os.path.abspath(__file__), "--one", v, "--seconds", str(args.seconds),
                   "--port", str(args.port + 10 * run + i), "--tree", args.tree] + (["--load"] if args.load else []) + \
                ["--set=" + x for x in args.set]
            out = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=True).stdout
            row = json.loads([line for line in out.splitlines() if line.startswith("ROW ")][-1][4:])
            results[v].append(row)
            print("run %d %-5s mpc %.1f %% optimizer %.1f %% fallback %d" % (run + 1, v, row["mpc"], row["optimizer"],
                                                                           row["fallback"]), flush=True)
    print(table(results, args.seconds, args.load))
    return 0


if __name__ == "__main__":
    sys.exit(main())
