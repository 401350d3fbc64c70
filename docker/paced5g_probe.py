#!/usr/bin/env python3
"""Kubernetes exec probe for the PACED-5G pods: asks the ROS master, over its XML-RPC API.

Why not `rosnode ping`: it exits 0 for a node the master has never heard of. And rospy nodes do
not re-register with a restarted master, so a node whose process is fine can still be lost to
the graph. This probe therefore fails unless the master (at ROS_MASTER_URI) knows the node by
name *now*, the registered URI is this pod's (host == ROS_IP when set), the node answers there
and every topic the node says it publishes or subscribes is registered at the master. Standard
library only, so it runs in any image and in the netns harness.

  paced5g-probe master [--wait SECONDS]       the master answers (init container: wait for it)
  paced5g-probe node NAME [--publishes TOPIC]... [--serves SERVICE]...
                                              NAME registered, reachable, with these topics/services

Exit 0 when healthy, 1 otherwise (the reason goes to stderr, which the kubelet records).
"""
import argparse
import os
import sys
import time
import xmlrpc.client
from urllib.parse import urlsplit

CALLER_ID = "/paced5g_probe"


class ProbeFailure(Exception):
    """The probed thing is not healthy; the message says why."""


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout):
        super().__init__()
        self._timeout = timeout

    def make_connection(self, host):
        conn = super().make_connection(host)
        conn.timeout = self._timeout
        return conn


def _proxy(uri, timeout):
    return xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout))


def _call(uri, method, timeout, *args):
    """One ROS XML-RPC call returning its value; ProbeFailure on transport error or code != 1."""
    try:
        code, msg, value = getattr(_proxy(uri, timeout), method)(CALLER_ID, *args)
    except (OSError, xmlrpc.client.Error) as e:
        raise ProbeFailure("%s at %s failed: %s" % (method, uri, e)) from e
    if code != 1:
        raise ProbeFailure("%s at %s: %s" % (method, uri, msg))
    return value


def master_uri():
    uri = os.environ.get("ROS_MASTER_URI", "")
    if not uri:
        raise ProbeFailure("ROS_MASTER_URI is not set")
    return uri


def check_master(timeout):
    """The master answers getPid."""
    _call(master_uri(), "getPid", timeout)


def wait_master(wait_s, timeout):
    """Poll the master until it answers or wait_s runs out (for an init container)."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return check_master(timeout)
        except ProbeFailure:
            if time.monotonic() >= deadline:
                raise
        time.sleep(0.5)


def _names_for(state_list, name):
    return {entry[0] for entry in state_list if name in entry[1]}


def check_node(name, publishes=(), serves=(), timeout=2.0, own_ip=None):
    """The master knows `name` now, at this pod's address, the node answers there, and the master
    still holds every publication and subscription the node itself reports (a node that touched
    a restarted master once, e.g. registering one topic, is known by name but half lost)."""
    master = master_uri()
    uri = _call(master, "lookupNode", timeout, name)
    host = urlsplit(uri).hostname
    if own_ip and host != own_ip:
        raise ProbeFailure("master has %s at %s, but this pod is %s" % (name, uri, own_ip))
    _call(uri, "getPid", timeout)
    own_pubs = {t for t, _type in _call(uri, "getPublications", timeout)}
    own_subs = {t for t, _type in _call(uri, "getSubscriptions", timeout)}
    pubs, subs, srvs = _call(master, "getSystemState", timeout)
    lost = sorted(own_pubs - _names_for(pubs, name)) + sorted(own_subs - _names_for(subs, name))
    if lost:
        raise ProbeFailure("master has lost %s's registration of %s (restarted?)" % (name, ", ".join(lost)))
    missing = sorted(set(publishes) - _names_for(pubs, name)) + sorted(set(serves) - _names_for(srvs, name))
    if missing:
        raise ProbeFailure("master lists no %s for %s" % (", ".join(missing), name))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="paced5g-probe", description=__doc__.split("\n")[0])
    ap.add_argument("--timeout", type=float, default=2.0, help="per XML-RPC call [s]")
    sub = ap.add_subparsers(dest="what", required=True)
    m = sub.add_parser("master")
    m.add_argument("--wait", type=float, default=0.0, help="keep trying for this long [s]")
    n = sub.add_parser("node")
    n.add_argument("name", help="resolved node name, e.g. /mpc")
    n.add_argument("--publishes", action="append", default=[], help="topic the node must publish")
    n.add_argument("--serves", action="append", default=[], help="service the node must provide")
    args = ap.parse_args(argv)
    try:
        if args.what == "master":
            wait_master(args.wait, args.timeout)
        else:
            check_node(args.name, args.publishes, args.serves, args.timeout, os.environ.get("ROS_IP") or None)
    except ProbeFailure as e:
        print("paced5g-probe: %s" % e, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
