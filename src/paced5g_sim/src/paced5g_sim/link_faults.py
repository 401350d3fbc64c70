"""Faults injected into a running link, and the control channel that asks for them (ROS-free).

A :class:`Fault` applies to one or both directions from ``after`` seconds after it is asked for,
for ``duration`` seconds; its window is in the channel's own seconds (:class:`FaultWindows`):

========== ====================================================================================
kind       effect on a datagram of that direction
========== ====================================================================================
delay      entering inside the window: ``extra`` seconds added to its drawn delay (a delay step;
           with FIFO order the ones after the step wait behind it, as on a real queue)
stall      due to leave inside the window: held, and released in order at the window's end
           (nothing leaves meanwhile; the queue bursts out), datagrams in flight included
outage     entering or due to leave inside the window: dropped (counted ``dropped_fault_outage``)
loss       entering inside the window: dropped by an extra loss model ``loss`` (any mapping of
           :mod:`paced5g_sim.link_loss`; counted ``dropped_fault_loss``), on top of the profile's
========== ====================================================================================

The link emulator takes faults at run time on its ``--control`` address: one JSON object per
UDP datagram, the fields of :class:`Fault`, e.g. ``{"kind": "stall", "duration": 4.0}``; it
answers each with ``{"ok": true, "id": n, "start": s, "end": s}`` (seconds since the emulator
started) or ``{"ok": false, "error": "..."}``. :func:`send_fault` is the client.
"""
import json
import random
import socket
from dataclasses import dataclass, field

from paced5g_msgs.params import Params
from paced5g_sim.link_loss import make_loss

KINDS = ("delay", "stall", "outage", "loss")
DIRECTIONS = ("up", "down", "both")


@dataclass
class Fault(Params):
    """One fault (see the module docstring): times in seconds, from the moment it is applied."""

    SECTION = "link fault"

    kind: str = ""
    duration: float = 0.0           # [s] > 0
    direction: str = "both"         # up | down | both
    after: float = 0.0              # [s] >= 0 from the moment the emulator takes it
    extra: float = 0.0              # delay: added delay [s] > 0
    loss: dict = field(default_factory=dict)   # loss: a loss model mapping (link_loss.make_loss)

    def check(self):
        if self.kind not in KINDS:
            raise ValueError("link fault: kind must be one of %s, got %r" % (", ".join(KINDS), self.kind))
        if self.direction not in DIRECTIONS:
            raise ValueError("link fault: direction must be up, down or both, got %r" % (self.direction,))
        if not (self.duration > 0 and self.after >= 0):
            raise ValueError("link fault: need duration > 0 and after >= 0")
        if self.kind == "delay" and not self.extra > 0:
            raise ValueError("link fault: a delay step needs extra > 0 [s]")
        if self.kind == "loss":
            try:
                make_loss(self.loss, random.Random(0))     # a bad model is an error now, not in the relay
            except ValueError as e:
                raise ValueError("link fault: loss: %s" % e) from None

    def applies_to(self, direction):
        return self.direction in ("both", direction)


def parse_fault(data):
    """A :class:`Fault` from a control datagram (bytes or str of one JSON object); ValueError if bad."""
    try:
        d = json.loads(data.decode("utf-8") if isinstance(data, bytes) else data)
    except (UnicodeDecodeError, ValueError) as e:
        raise ValueError("link fault: not JSON: %s" % e) from None
    return Fault.from_dict(d)


class FaultWindows:
    """The faults of one direction, each a window [start, end) on the channel's clock [s]."""

    def __init__(self, seed=1, name="up"):
        self.windows = []     # (start, end, Fault, loss model or None)
        self._rng = random.Random("paced5g-link/%s/%s/fault-loss" % (seed, name))

    def add(self, fault, now):
        """Apply ``fault`` asked for at ``now``; returns its window (start, end)."""
        start = now + fault.after
        loss = make_loss(fault.loss, self._rng) if fault.kind == "loss" else None
        self.windows.append((start, start + fault.duration, fault, loss))
        return start, start + fault.duration

    def _active(self, kind, t):
        return [w for w in self.windows if w[2].kind == kind and w[0] <= t < w[1]]

    def outage(self, t):
        return bool(self._active("outage", t))

    def lost(self, t):
        """Whether an active loss fault drops a datagram entering at ``t`` (each model draws)."""
        return any([w[3].lost() for w in self._active("loss", t)])

    def extra_delay(self, t):
        return sum(w[2].extra for w in self._active("delay", t))

    def release(self, dep):
        """The departure of a datagram due at ``dep`` once every stall covering it has ended."""
        while True:
            ends = [w[1] for w in self._active("stall", dep)]
            if not ends:
                return dep
            dep = max(ends)


def send_fault(address, fault, timeout=2.0):
    """Ask the link emulator at ``address`` (host, port) for ``fault`` (a Fault or its mapping);
    returns its answer. Raises ValueError when refused, TimeoutError without an answer. One
    datagram, never repeated: a late answer must not make a fault apply twice (on loopback a
    datagram is not lost)."""
    if isinstance(fault, Fault):
        fault = fault.to_dict()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(timeout)
        s.sendto(json.dumps(fault).encode("utf-8"), tuple(address))
        try:
            reply = json.loads(s.recv(65535).decode("utf-8"))
        except socket.timeout:
            raise TimeoutError("no answer from the link emulator's control address %s:%d" % tuple(address)) from None
    if not reply.get("ok"):
        raise ValueError("link emulator refused the fault %s: %s" % (fault, reply.get("error")))
    return reply
