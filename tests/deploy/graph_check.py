#!/usr/bin/env python3
"""What `kubectl exec` into a pod would show: the edge graph as its master sees it, as JSON.

Run by the netns harness inside a pod's network namespace with that pod's environment
(ROS_MASTER_URI by Service name). Standard library only, except --echo, which subscribes
with rospy (a TCPROS connection to the publisher at the address it registered).

  graph_check.py state                    {"nodes": {name: uri}, "publishers": {topic: [nodes]}, ...}
  graph_check.py echo TOPIC [--timeout S] {"topic": T, "bytes": n, "publisher": node} once a message arrives
  graph_check.py master                  {"pid": the master's process id}
  graph_check.py connections NODE         {"subscriptions": [[topic, publisher uri or node]...]} via getBusInfo
"""
import argparse
import json
import os
import sys
import xmlrpc.client

CALLER = "/paced5g_graph_check"


def _call(uri, method, *args):
    code, msg, value = getattr(xmlrpc.client.ServerProxy(uri), method)(CALLER, *args)
    if code != 1:
        raise RuntimeError("%s: %s" % (method, msg))
    return value


def state():
    master = os.environ["ROS_MASTER_URI"]
    pubs, subs, srvs = _call(master, "getSystemState")
    names = sorted({n for group in (pubs, subs, srvs) for _, ns in group for n in ns})
    nodes = {}
    for n in names:
        try:
            nodes[n] = _call(master, "lookupNode", n)
        except RuntimeError:
            nodes[n] = None
    return {"nodes": nodes, "publishers": {t: ns for t, ns in pubs}, "subscribers": {t: ns for t, ns in subs},
            "services": {s: ns for s, ns in srvs}}


def connections(node):
    uri = _call(os.environ["ROS_MASTER_URI"], "lookupNode", node)
    info = _call(uri, "getBusInfo")
    # [connectionId, destinationId, direction, transport, topic, connected, ...]
    return {"node": node, "uri": uri,
            "links": [{"peer": c[1], "direction": c[2], "transport": c[3], "topic": c[4]} for c in info]}


def echo(topic, timeout):
    import rospy

    rospy.init_node("paced5g_graph_check", anonymous=True, disable_signals=True)
    msg = rospy.wait_for_message(topic, rospy.AnyMsg, timeout=timeout)
    header = msg._connection_header
    return {"topic": topic, "bytes": len(msg._buff), "publisher": header.get("callerid"), "type": header.get("type")}


def main(argv=None):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="what", required=True)
    sub.add_parser("state")
    sub.add_parser("master")
    e = sub.add_parser("echo")
    e.add_argument("topic")
    e.add_argument("--timeout", type=float, default=10.0)
    c = sub.add_parser("connections")
    c.add_argument("node")
    args = ap.parse_args(argv)
    if args.what == "state":
        out = state()
    elif args.what == "master":
        out = {"pid": _call(os.environ["ROS_MASTER_URI"], "getPid")}
    elif args.what == "echo":
        out = echo(args.topic, args.timeout)
    else:
        out = connections(args.node)
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
