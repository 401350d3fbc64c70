#!/usr/bin/env python3
"""Latency, throughput and CPU cost of the tunnel on loopback; prints tables.

1. UDP only: two Endpoints in two processes (odometry up at 100 Hz, commands down at 30 Hz,
   genpy messages, decoding included) against raw sockets carrying the same bytes the same
   way. Latency = receive callback - send call (CLOCK_MONOTONIC, shared by the processes).
2. ROS: a probe node on each graph (onboard: publishes uav/odometry 100 Hz, receives
   cmd_stamped; edge: publishes cmd_stamped 30 Hz, receives uav/odometry and cmd_old). Once
   on ONE master with no tunnel (a bare rospy pair; the onboard probe republishes cmd_stamped
   as cmd_old itself), once on TWO masters joined by the two udp_tunnel nodes. Latency =
   receive time - header.stamp (wall clock, one machine). "Added" = tunnel - bare.
3. Sustained rate without loss, per direction: odometry at increasing rates (core endpoints,
   then the ROS path through both nodes with queue sizes 1000), with the CPU time per message
   of the receiving process (core) or of each tunnel node (ROS).

4. ``--flood`` (only this part): legitimate odometry latency and command gaps with no flood and
   with 10k, 30k and 100k forged datagrams/s at each end (library endpoints, loopback), with
   random session ids and with the live one, against issue #13's targets; ``--check`` exits 1 when one is missed (tunnelbench/flood.py).

    python src/paced5g_tunnel/bench/bench_tunnel.py [--seconds 15] [--only core|ros|rate]
    python src/paced5g_tunnel/bench/bench_tunnel.py --flood [--flood-seconds 5] [--check]

Needs ROS (rospy, genpy, roscore, roslaunch) and the workspace built (source scripts/env.sh).
The parts live in bench/tunnelbench/ (common, core, probes, graphs, ros); this script is the
command line, and the probe processes the ROS parts start are this script with ``--probe``.
"""
import argparse
import sys
import tempfile

from tunnelbench import core, flood, probes, ros


def loadavg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--only", choices=["core", "ros", "rate"])
    ap.add_argument("--rates", default="1000,2000,5000,8000,12000")
    ap.add_argument("--flood", action="store_true", help="part 4 only: forged-datagram floods")
    ap.add_argument("--flood-seconds", type=float, default=5.0)
    ap.add_argument("--flood-rates", default=",".join(str(r) for r in flood.RATES))
    ap.add_argument("--flood-kinds", default="random,live", help="forged sessions: random, live (the peer's)")
    ap.add_argument("--flood-priority", type=int, default=0,
                    help="--flood: SCHED_FIFO priority of the edge's receive thread (0: normal), as `realtime` sets it")
    ap.add_argument("--check", action="store_true", help="--flood: exit 1 when a target is missed")
    ap.add_argument("--probe", choices=["edge", "onboard"], help=argparse.SUPPRESS)
    ap.add_argument("--schedule", default="", help=argparse.SUPPRESS)
    ap.add_argument("--warmup", type=float, default=3.0, help=argparse.SUPPRESS)
    ap.add_argument("--commands", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--loopback", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.probe:
        args.schedule = [tuple(float(x) for x in s.split(":")) for s in args.schedule.split(",") if s]
        return (probes.probe_edge if args.probe == "edge" else probes.probe_onboard)(args)
    print("load average before: %s" % loadavg())
    if args.flood:
        rows = flood.run_flood(args.flood_seconds, [int(r) for r in args.flood_rates.split(",")],
                               kinds=tuple(args.flood_kinds.split(",")), priority=args.flood_priority)
        print("\nload average after: %s" % loadavg())
        return 1 if args.check and not all(flood.verdict(r)[1] for r in rows) else 0
    with tempfile.TemporaryDirectory(prefix="p5bench-") as tmp:
        if args.only in (None, "core"):
            core.run_core(args.seconds)
        if args.only in (None, "ros"):
            ros.run_ros_latency(args.seconds, tmp)
        if args.only in (None, "rate"):
            ros.run_rate([int(r) for r in args.rates.split(",")], tmp)
    print("\nload average after: %s" % loadavg())


if __name__ == "__main__":
    sys.exit(main())
