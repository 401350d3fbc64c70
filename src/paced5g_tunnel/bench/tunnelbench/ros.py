"""Parts 2 and 3 through ROS: latency with and without the tunnel, and the sustained rate.

Latency = receive time - header.stamp (wall clock, one machine); "added" = tunnel - bare pair.
The sustained rate runs the probes' schedule through both tunnel nodes (queue sizes 1000) and
samples each node's CPU around every step.
"""
import json
import os
import signal

from tunnelbench.common import bench_configs, cpu_of, kernel_drops, result_of
from tunnelbench.core import core_rate
from tunnelbench.graphs import Graphs


def run_ros_latency(seconds, tmp):
    cases = [("bare rospy pair, one master (round trip: the probe republishes)", False, None),
             ("tunnel, two masters, edge queued publish", True, bench_configs(tmp, "queued", direct=False)),
             ("tunnel, two masters, edge direct_publish", True, bench_configs(tmp, "direct", direct=True))]
    rows = []
    for name, tunnel, cfgs in cases:
        g = Graphs(tunnel, tmp, cfgs)
        try:
            warm = 4.0
            edge = g.probe("edge", "--seconds", str(seconds), "--warmup", str(warm), "--commands")
            onboard = g.probe("onboard", "--schedule", "100:%g" % seconds, "--warmup", str(warm),
                              *([] if tunnel else ["--loopback"]))
            o = result_of(onboard, seconds + 60)
            e = result_of(edge, seconds + 60)
            rows.append((name, e["odom"], o["cmd"], e["rtt"], o["cmd_vel"]))
        finally:
            g.close()
    print("\n2. ROS publish -> ROS receive, ms  [%.0f s; odometry 100 Hz up + commands 30 Hz down at once]" % seconds)
    print("| path | odometry up p50 | p99 | n | command down (cmd_stamped) p50 | p99 | n "
          "| command -> cmd_vel p50 | p99 | cmd -> cmd_old round trip p50 | p99 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, od, cd, rt, cv in rows:
        print("| %s | %.3f | %.3f | %d | %.3f | %.3f | %d | %s | %s | %.3f | %.3f |" % (
            name, od["p50"], od["p99"], od["n"], cd["p50"], cd["p99"], cd["n"],
            "%.3f" % cv["p50"] if cv["n"] else "-", "%.3f" % cv["p99"] if cv["n"] else "-", rt["p50"], rt["p99"]))
    _, bo, bc, br, _ = rows[0]
    for name, to, tc, tr, tv in rows[1:]:
        print("| **added: %s** | **%.3f** | **%.3f** | | **%.3f** | **%.3f** | | %.3f | %.3f | %.3f | %.3f |" % (
            name.split(", ", 1)[1], to["p50"] - bo["p50"], to["p99"] - bo["p99"], tc["p50"] - bc["p50"],
            tc["p99"] - bc["p99"], tv["p50"] - bc["p50"], tv["p99"] - bc["p99"], tr["p50"] - br["p50"],
            tr["p99"] - br["p99"]))
    print("(command -> cmd_vel has no bare counterpart; its 'added' is against the bare command hop)")
    return rows


def ros_rate(tunnel, rates, secs, tmp, cfgs):
    """[(published, received, {role: node CPU s})] per rate, through the tunnel or a bare pair."""
    g = Graphs(tunnel, tmp, cfgs)
    try:
        warm = 4.0
        schedule = ",".join("%g:%g" % (r, secs) for r in rates)
        edge = g.probe("edge", "--seconds", str(warm + sum(secs + 3.0 for _ in rates)), "--warmup", "0")
        onboard = g.probe("onboard", "--schedule", schedule, "--warmup", str(warm))
        pids = {role: g.node_pid(role) for role in ("edge", "onboard")} if tunnel else {}
        cpu, c0, marks = [], {}, []
        for line in onboard.stdout:          # the probe marks each step: sample the nodes around it
            ev = json.loads(line) if line.startswith("{") else {}
            if ev.get("mark") == "start":
                c0 = {r: cpu_of(p) for r, p in pids.items()}
            elif ev.get("mark") == "end":
                cpu.append({r: cpu_of(p) - c0[r] for r, p in pids.items()})
                ev["kernel_drops"] = kernel_drops(g.edge_port) if tunnel else 0
                marks.append(ev)
            elif "sent" in ev:
                o = ev
                break
        onboard.wait(30)
        os.killpg(edge.pid, signal.SIGINT)   # it has counted everything by now
        e = result_of(edge, 60)
    finally:
        g.close()
    rows = []
    for k in range(len(rates)):
        prev = marks[k - 1] if k else {}
        m = marks[k]
        sent_by_node = m.get("node_messages", 0) - prev.get("node_messages", 0)
        rows.append((o["sent"][k], e["counts"].get("e%d" % k, 0), cpu[k] if tunnel else {"onboard": 0.0, "edge": 0.0},
                     sent_by_node, m["kernel_drops"] - prev.get("kernel_drops", 0)))
    return rows


def run_rate(rates, tmp, secs=3.0):
    core, got, size = core_rate(rates, secs)
    _, got_checked, _ = core_rate(rates, secs, check_only=True)
    # ROS path through both nodes (queue sizes 1000 for the test, queued and direct publishing),
    # and a bare pair for reference
    bare = ros_rate(False, rates, secs, tmp, None)
    queued = ros_rate(True, rates, secs, tmp, bench_configs(tmp, "q1000", 1000))
    direct = ros_rate(True, rates, secs, tmp, bench_configs(tmp, "q1000d", 1000, direct=True))
    print("\n3. Sustained odometry rate, onboard -> edge, without loss? (%.0f s per step; Odometry %d B)"
          % (secs, size))
    print("| offered [msg/s] | core: received / sent | core CPU/msg: sender | receiver "
          "| receiver, layout check only (the node's edge codecs) "
          "| ROS bare pair: received / published | ROS tunnel queued: received / published "
          "[sent by onboard node; edge kernel drops] | CPU/msg onboard node | edge node "
          "| ROS tunnel direct_publish: received / published [sent; drops] | CPU/msg onboard node | edge node |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    mark = lambda a, b: "%d / %d%s" % (a, b, "" if a == b else " (loss)")  # noqa: E731
    for k, (rate, n, cpu_s) in enumerate(core):
        rc, rcpu = got.get("e%d" % k, (0, float("nan")))
        rcc, rccpu = got_checked.get("e%d" % k, (0, float("nan")))
        cells = []
        for ts, tr, cpu, node_sent, kdrops in (queued[k], direct[k]):
            cells.append("%s [%d; %d] | %.1f us | %.1f us" % (
                mark(tr, ts), node_sent, kdrops, cpu["onboard"] / max(1, tr) * 1e6, cpu["edge"] / max(1, tr) * 1e6))
        print("| %d | %s | %.1f us | %.1f us | %.1f us (%d received) | %s | %s |" % (
            rate, mark(rc, n), cpu_s * 1e6, rcpu * 1e6, rccpu * 1e6, rcc, mark(bare[k][1], bare[k][0]),
            " | ".join(cells)))
    return core, got, bare, queued, direct
