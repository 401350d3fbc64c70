"""Helpers for the tunnel tests: real endpoint pairs on loopback, with a man in the middle.

(A uniquely named module rather than conftest.py, which other packages' tests may also have.)
"""
import os
import select
import socket
import threading
import time

import yaml

from paced5g_tunnel.config import TunnelConfig

CONFIG_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "config")


def load_params(role):
    with open(os.path.join(CONFIG_DIR, "%s.yaml" % role)) as f:
        return yaml.safe_load(f)["udp_tunnel"]


def wait_until(pred, timeout=5.0):
    """Poll ``pred`` until true or ``timeout`` s passed; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v or time.monotonic() > deadline:
            return v
        time.sleep(0.001)


class Collector:
    """An Endpoint handler that records deliveries and lets a test wait for them."""

    def __init__(self):
        self.items = []
        self._cond = threading.Condition()

    def __call__(self, topic, obj, payload, delivery):
        with self._cond:
            self.items.append((topic.name, obj, payload, delivery))
            self._cond.notify_all()

    def wait_for(self, n, timeout=5.0):
        with self._cond:
            return self._cond.wait_for(lambda: len(self.items) >= n, timeout)

    def payloads(self, name=None):
        return [p for t, _, p, _ in self.items if name is None or t == name]


class Relay:
    """Forwards datagrams between the onboard endpoint and the edge like the link emulator
    (a NAT: the edge sees the relay's address), records them, and can hold them back."""

    def __init__(self, edge_addr):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)   # tests send bursts
        self.sock.bind(("127.0.0.1", 0))
        self.edge_addr = edge_addr
        self.onboard_addr = None
        self.up, self.down = [], []      # recorded datagrams onboard->edge, edge->onboard
        self.hold_up = self.hold_down = False
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    @property
    def address(self):
        return self.sock.getsockname()

    def _run(self):
        while not self._stop.is_set():
            r, _, _ = select.select([self.sock], [], [], 0.05)
            if not r:
                continue
            try:
                data, src = self.sock.recvfrom(65536)
            except OSError:
                continue
            if src == tuple(self.edge_addr):
                self.down.append(data)
                if not self.hold_down and self.onboard_addr:
                    self.sock.sendto(data, self.onboard_addr)
            else:
                self.onboard_addr = src
                self.up.append(data)
                if not self.hold_up:
                    self.sock.sendto(data, self.edge_addr)

    def inject_up(self, data):
        self.sock.sendto(data, self.edge_addr)

    def inject_down(self, data):
        self.sock.sendto(data, self.onboard_addr)

    def close(self):
        self._stop.set()
        self._t.join(2.0)
        self.sock.close()


class Pair:
    def __init__(self, edge, onboard, relay, got_edge, got_onboard):
        self.edge, self.onboard, self.relay = edge, onboard, relay
        self.got_edge, self.got_onboard = got_edge, got_onboard

    def confirmed(self):
        return self.edge.sessions.current is not None and self.onboard.sessions.current is not None

    def close(self):
        for x in (self.onboard, self.edge, self.relay):
            if x is not None:
                x.close()


def make_config(role, **over):
    d = load_params(role)
    d.update(over)
    return TunnelConfig.from_dict(d)
