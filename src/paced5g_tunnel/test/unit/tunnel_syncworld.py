"""A deterministic tunnel world for the attack tests: real loopback sockets, no threads, one
simulated clock.

Both endpoints and a relay (the link / NAT, which an attacker on the path may drive) are pumped
by the test itself: ``advance(dt)`` moves the simulated clock, runs the endpoints' timers and
then moves datagrams until none is left in any socket. A datagram sent on loopback is in the
receiver's queue when ``sendto`` returns, so "none left" is exact; ``settle`` still looks twice.
"""
import select
import socket

from tunnel_testlib import Collector, make_config

from paced5g_tunnel import wire
from paced5g_tunnel.endpoint import Endpoint

EDGE_CLOCK_OFFSET = 1234.5   # [s] the edge's wall clock minus the drone's: never assumed to be 0


class SimClock:
    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t

    def wall_ns(self, offset=0.0):
        return lambda: int(round((self.t + offset) * 1e9))


class SyncRelay:
    """Forwards onboard <-> edge; ``hold(datagram, direction, now)`` may return a release time
    instead of forwarding now (``None``: forward); records everything it saw."""

    def __init__(self, edge_addr):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.edge_addr = tuple(edge_addr)
        self.onboard_addr = None
        self.up, self.down = [], []
        self.hold = lambda data, direction, now: None
        self.held = []           # (release time, order, data, destination)
        self._order = 0

    @property
    def address(self):
        return self.sock.getsockname()

    def pump(self, now):
        n = 0
        while True:
            try:
                data, src = self.sock.recvfrom(65536)
            except BlockingIOError:
                break
            n += 1
            if src == self.edge_addr:
                self.down.append(data)
                direction, dst = "down", self.onboard_addr
            else:
                self.onboard_addr = src
                self.up.append(data)
                direction, dst = "up", self.edge_addr
            if dst is None:
                continue
            t = self.hold(data, direction, now)
            if t is None:
                self.sock.sendto(data, dst)
            else:
                self._order += 1
                self.held.append((t, self._order, data, dst))
        due = sorted(h for h in self.held if h[0] <= now)
        self.held = [h for h in self.held if h[0] > now]
        for _, _, data, dst in due:
            self.sock.sendto(data, dst)
            n += 1
        return n

    def close(self):
        self.sock.close()


class SyncWorld:
    """An edge and an onboard endpoint (fake clocks) joined by a SyncRelay; ``clock``: share
    another world's (two pairs on one time line)."""

    def __init__(self, key, edge=None, onboard=None, onboard_handler=None, clock=None):
        self.clock = clock or SimClock()
        self.got_edge, self.got_onboard = Collector(), Collector()
        self.edge = self.make_edge(key, **(edge or {}))
        self.relay = SyncRelay(self.edge.address)
        self.onboard = self.make_onboard(key, onboard_handler, **(onboard or {}))
        self.extra = []          # other endpoints / sockets the test wants pumped and closed

    def make_edge(self, key, handler=None, **over):
        cfg = make_config("edge", **dict({"listen": "127.0.0.1:0"}, **over))
        return Endpoint(cfg, key, handler=handler or self.got_edge, clock=self.clock,
                        wall_ns=self.clock.wall_ns(EDGE_CLOCK_OFFSET))

    def make_onboard(self, key, handler=None, peer=None, **over):
        peer = peer or self.relay.address
        cfg = make_config("onboard", **dict({"listen": "127.0.0.1:0", "peer": "127.0.0.1:%d" % peer[1]}, **over))
        return Endpoint(cfg, key, handler=handler or self.got_onboard, clock=self.clock,
                        wall_ns=self.clock.wall_ns(0.0))

    def endpoints(self):
        return [e for e in [self.edge, self.onboard] + self.extra if isinstance(e, Endpoint)]

    def settle(self, max_rounds=1000):
        quiet = 0
        for _ in range(max_rounds):
            moved = self.relay.pump(self.clock.t)
            for ep in self.endpoints():
                moved += ep.poll(0.0)
            if moved:
                quiet = 0
                continue
            quiet += 1
            if quiet >= 2:
                return
            socks = [ep.sock for ep in self.endpoints()] + [self.relay.sock]
            select.select(socks, [], [], 0.001)
        raise AssertionError("the world did not settle")

    def advance(self, dt):
        self.clock.t += dt
        for ep in self.endpoints():
            ep.tick()
        self.settle()

    def paired(self):
        return (self.onboard is not None and self.edge.sessions.current is not None
                and self.onboard.sessions.current is not None)

    def run_until(self, pred, seconds, dt=0.01):
        """Advance in steps of ``dt`` until ``pred()`` or ``seconds`` passed; the time it took or None."""
        t0 = self.clock.t
        while self.clock.t - t0 < seconds:
            if pred():
                return self.clock.t - t0
            self.advance(dt)
        return self.clock.t - t0 if pred() else None

    def close(self):
        for x in self.endpoints() + [self.relay]:
            x.close()
        for x in self.extra:
            if not isinstance(x, Endpoint):
                x.close()


def is_data(d, topic=None):
    """A data datagram (of ``topic``), not a control record."""
    h = wire.unpack_header(d)
    return not h.flags & wire.FLAG_CONTROL and (topic is None or h.topic_id == topic)


def attacker_socket(world):
    """A non-blocking loopback socket that ``world`` closes."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    world.extra.append(s)
    return s


def received(sock):
    """Every (datagram, source) waiting on a non-blocking socket."""
    out = []
    while True:
        try:
            out.append(sock.recvfrom(65536))
        except BlockingIOError:
            return out
