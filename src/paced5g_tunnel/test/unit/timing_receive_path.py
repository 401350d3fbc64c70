#!/usr/bin/env python3
"""CPU per received datagram on the legitimate path (not a test: a timing script, issue #13).

Two Endpoints on loopback sockets, no threads: the script pairs them, then the sender sends
``--batch`` messages and the receiver's ``poll`` drains them; the receiver's thread CPU time over
the datagrams it handled is the cost of one datagram from recvfrom to the handler (no codec).
Both flows: odometry up (600 B, the edge receives) and commands down (120 B, the onboard endpoint
receives, with its freshness gate); and forged datagrams with random session ids (data, and control
records of the right length), per datagram handled or shed; and the receive path without the
socket calls on pre-made datagrams (what ``poll`` calls per datagram; the least noisy comparison). Prints the median of ``--runs``.

Compare two versions of the package side by side by pointing PYTHONPATH at each in one shell:
``python timing_receive_path.py`` (the workspace's) and
``PYTHONPATH=/path/to/old/src:$PYTHONPATH python timing_receive_path.py``.
"""
import argparse
import os
import random
import socket
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tunnel_testlib as lib  # noqa: E402

from paced5g_tunnel import keyfile  # noqa: E402
from paced5g_tunnel.endpoint import Endpoint  # noqa: E402

CMD, ODOM = 1, 2


def paired_endpoints():
    key = keyfile.generate_key()
    got = {"edge": 0, "onboard": 0}

    def counter(role):
        def handler(topic, obj, payload, delivery):
            got[role] += 1
        return handler

    edge = Endpoint(lib.make_config("edge", listen="127.0.0.1:0"), key, handler=counter("edge"))
    onboard = Endpoint(lib.make_config("onboard", listen="127.0.0.1:0", peer="127.0.0.1:%d" % edge.address[1]),
                       key, handler=counter("onboard"))
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        for ep in (onboard, edge):
            ep.tick()
            ep.poll(0.005)
        if edge.sessions.current is not None and onboard.sessions.current is not None:
            break
    else:
        raise RuntimeError("no handshake")
    for _ in range(20):                     # let the last handshake / clock records land
        for ep in (onboard, edge):
            ep.poll(0.002)
    return edge, onboard, got


def cost(sender, receiver, topic, payload, batch, got, role):
    n0, handled = got[role], 0
    cpu = 0.0
    for _ in range(batch // 100):
        for _ in range(100):
            sender.send(topic, payload)
        c0 = time.thread_time()
        target = got[role] + 100
        deadline = time.monotonic() + 2.0
        while got[role] < target and time.monotonic() < deadline:
            handled += receiver.poll(0.01)
        cpu += time.thread_time() - c0
    delivered = got[role] - n0
    return cpu / max(1, handled), delivered


def forged_cost(edge, kind, batch, rng):
    """CPU per forged datagram at the edge: random session ids, data or control records."""
    from paced5g_tunnel import wire
    atk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    flags = wire.FLAG_UP | (wire.FLAG_CONTROL if kind == "control" else 0)
    topic = 0 if kind == "control" else ODOM
    dgrams = [wire.pack_header(flags, topic, 0, 1, rng.getrandbits(64), rng.getrandbits(31) + 1, 0)
              + bytes(rng.getrandbits(8) for _ in range(57)) for _ in range(200)]
    handled, cpu = 0, 0.0
    for _ in range(batch // 200):
        for d in dgrams:
            atk.sendto(d, edge.address)
        c0 = time.thread_time()
        got = 0
        while got < 200:
            n = edge.poll(0.05)
            if not n:
                break
            got += n
        cpu += time.thread_time() - c0
        handled += got
    atk.close()
    return cpu / max(1, handled), handled


class _Capture:
    """Stands in for a sender's socket: keeps the datagrams instead of sending them."""

    def __init__(self, real):
        self.real, self.out = real, []

    def sendto(self, data, addr):
        self.out.append(data)

    def __getattr__(self, name):
        return getattr(self.real, name)


def direct_cost(sender, receiver, topic, payload, n):
    """CPU per datagram of the receive path without the socket calls, on ``n`` fresh datagrams."""
    real = sender.sock
    sender.sock = cap = _Capture(real)
    try:
        for _ in range(n):
            sender.send(topic, payload)
    finally:
        sender.sock = real
    addr = real.getsockname()[:2]
    delivered = receiver.stats.topics[topic].messages
    # what poll calls per datagram: since #13 _guarded under one lock per wake-up, before it
    # handle_datagram (one lock per datagram)
    handle = getattr(receiver, "_guarded", None) or receiver.handle_datagram
    c0 = time.thread_time()
    with receiver._rx_lock:
        for d in cap.out:
            handle(d, addr)
    cpu = time.thread_time() - c0
    return cpu / len(cap.out), receiver.stats.topics[topic].messages - delivered


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=5000)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    import paced5g_tunnel
    print("package: %s" % os.path.dirname(paced5g_tunnel.__file__))
    rows = {"odometry up (edge receives)": [], "command down (onboard receives)": [],
            "odometry up, no socket calls": [], "command down, no socket calls": [],
            "forged data, random session (edge)": [], "forged control, random instance (edge)": []}
    rng = random.Random(1)
    for _ in range(args.runs):
        edge, onboard, got = paired_endpoints()
        try:
            c, n = cost(onboard, edge, ODOM, os.urandom(600), args.batch, got, "edge")
            rows["odometry up (edge receives)"].append((c, n))
            c, n = cost(edge, onboard, CMD, os.urandom(120), args.batch, got, "onboard")
            rows["command down (onboard receives)"].append((c, n))
            rows["odometry up, no socket calls"].append(direct_cost(onboard, edge, ODOM, os.urandom(600),
                                                                         args.batch))
            rows["command down, no socket calls"].append(direct_cost(edge, onboard, CMD, os.urandom(120),
                                                                          args.batch))
            rows["forged data, random session (edge)"].append(forged_cost(edge, "data", args.batch, rng))
            rows["forged control, random instance (edge)"].append(forged_cost(edge, "control", args.batch, rng))
        finally:
            edge.close()
            onboard.close()
    print("| flow | us per datagram (median of %d) | runs | handled per run |" % args.runs)
    print("|---|---|---|---|")
    for name, vals in rows.items():
        us = [c * 1e6 for c, _ in vals]
        print("| %s | %.1f | %s | %s |" % (name, statistics.median(us), " ".join("%.1f" % u for u in us),
                                          " ".join(str(n) for _, n in vals)))


if __name__ == "__main__":
    main()
