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

    python src/paced5g_tunnel/bench/bench_tunnel.py [--seconds 15] [--only core|ros|rate]

Needs ROS (rospy, genpy, roscore, roslaunch) and the workspace built (source scripts/env.sh).
The parts live in bench/tunnelbench/ (common, core, probes, graphs, ros); this script is the
command line, and the probe processes the ROS parts start are this script with ``--probe``.
"""
import argparse
import sys
import tempfile

from tunnelbench import core, probes, ros


def loadavg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--only", choices=["core", "ros", "rate"])
    ap.add_argument("--rates", default="1000,2000,5000,8000,12000")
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
