"""The handshake that pairs two live endpoint processes, and what each remembers (ROS-free).

Every process draws a random 64-bit *instance* id at start; its control records carry it as
their session id. An authentic control record proves only that it was made with the key at
*some* time: it may be a recording of an earlier run, replayed. So a pairing is made only from
records that echo a nonce the receiving process drew itself, recently:

1. The onboard endpoint (the one that dials) puts a fresh challenge c_O in every control record.
2. The edge answers a record of an instance it is not paired with by sending, to the record's
   source address, ``(echo=c_O, challenge=c_E, paired=0)`` with a fresh c_E (a *response*;
   budgeted per source address, it carries nothing that can steer the edge or the drone). One
   response is pending per instance: while it is young (``challenge_ttl`` / 2) every later
   request of that instance gets the same (c_O, c_E) again, so a confirmation in flight matches
   whatever the round trip, and a recording of one instance cannot fill the table.
3. The onboard endpoint pairs on a response that echoes one of its challenges of the last
   ``challenge_ttl`` s, forgets all its earlier challenges (a relayed old response can never
   pair again), and confirms to its configured peer with ``(echo=c_E, paired=c_O)``.
4. The edge pairs on a record of the instance it responded to that echoes c_E with that c_O.

Both then carry ``(echo=theirs, paired=ours)`` in their control records (``in_pairing``). The
traffic keys of a pairing are derived from both instance ids and both challenges (crypto.py), so
the traffic of every pairing is new to the network, and its sessions start at seq 1. A new
pairing retires the previous one's traffic session id (dropped before any cryptography from then
on), but never its peer *instance*: that process may be alive (a second edge holding the key, a
pairing an attacker made by relaying), and must be able to pair again by echoing a fresh nonce.
Its control window is kept, so its recorded records stay refused.

Replay state of control records is kept per peer instance (LRU, ``max_instances``): a replayed
record of an instance seen before is refused (``replay``) however many others came in between,
and a pairing seals its instance's window through the confirming record (nothing at or below it
is accepted).
"""
import os
import struct
from collections import OrderedDict, deque

from paced5g_tunnel.replay import ReplayWindow

ROLES = ("edge", "onboard")


def random_u64(rng=os.urandom):
    """A uniformly random non-zero 64-bit integer."""
    while True:
        v = struct.unpack(">Q", rng(8))[0]
        if v:
            return v


class Pairing:
    """One pairing with a live peer instance: both traffic sessions and the nonces behind them."""

    __slots__ = ("peer", "ours", "theirs", "rx_sid", "rx_cipher", "window", "tx_sid", "tx_cipher", "since")

    def __init__(self, peer, ours, theirs, rx, tx, window_size, now):
        self.peer, self.ours, self.theirs = peer, ours, theirs
        self.rx_sid, self.rx_cipher = rx
        self.tx_sid, self.tx_cipher = tx
        self.window = ReplayWindow(window_size)
        self.since = now

    @property
    def sid(self):
        """The peer's traffic session id (what "the peer's session" means to stats and tests)."""
        return self.rx_sid


class _Lru(OrderedDict):
    """An OrderedDict that forgets its oldest entries beyond ``limit``."""

    def __init__(self, limit):
        OrderedDict.__init__(self)
        self.limit = limit

    def put(self, k, v):
        self[k] = v
        self.move_to_end(k)
        while len(self) > self.limit:
            self.popitem(last=False)


class Handshake:
    def __init__(self, keyring, role, instance, window_size=1024, control_window=64, max_instances=4096,
                 max_retired=256, max_pending=256, challenge_ttl=5.0, challenge_refresh=0.2, rng=os.urandom):
        if role not in ROLES:
            raise ValueError("role must be 'edge' or 'onboard', got %r" % (role,))
        self.keyring = keyring
        self.role = role
        self.instance = instance
        self.window_size = window_size
        self.control_window = control_window
        self.challenge_ttl = challenge_ttl
        self.challenge_refresh = challenge_refresh
        self._rng = rng
        self.current = None                        # the Pairing
        self._windows = _Lru(max_instances)        # peer instance -> ReplayWindow of its control records
        self._retired = _Lru(max_retired)          # traffic session ids of replaced pairings
        self._challenges = deque()                 # onboard: (value, t_issued), newest last
        self._pending = _Lru(max_pending)          # edge: instance -> (c_E, c_O, t_issued), one each

    # ------------------------------------------------------------ replay state
    def is_retired(self, sid):
        return sid in self._retired

    def window(self, instance):
        """The replay window of a peer instance's control records, or None if never seen."""
        w = self._windows.get(instance)
        if w is not None:
            self._windows.move_to_end(instance)
        return w

    def remember(self, instance):
        """A new window for an instance whose first record just authenticated."""
        w = ReplayWindow(self.control_window)
        self._windows.put(instance, w)
        return w

    # ------------------------------------------------------------ nonces
    def issue_challenge(self, now):
        """Onboard: the challenge to send now (reused for ``challenge_refresh`` s, then fresh)."""
        if self._challenges and now - self._challenges[-1][1] < self.challenge_refresh:
            return self._challenges[-1][0]
        v = random_u64(self._rng)
        self._challenges.append((v, now))
        while len(self._challenges) > 64:
            self._challenges.popleft()
        return v

    def challenge_valid(self, echo, now):
        """Onboard: ``echo`` is one of our challenges of the last ``challenge_ttl`` s, never paired on."""
        if not echo:
            return False
        for v, t in self._challenges:
            if v == echo and now - t <= self.challenge_ttl:
                return True
        return False

    def respond(self, instance, c_onboard, now):
        """Edge: (c_E, c_O) of the response to a request of ``instance`` carrying ``c_onboard``: the
        pending ones while younger than ``challenge_ttl`` / 2 (the drone accepts its c_O for
        ``challenge_ttl``), else new ones."""
        p = self._pending.get(instance)
        if p is not None and now - p[2] <= self.challenge_ttl / 2.0:
            return p[0], p[1]
        c = random_u64(self._rng)
        self._pending.put(instance, (c, c_onboard, now))
        return c, c_onboard

    def confirms(self, instance, echo, paired, now):
        """Edge: a record of ``instance`` with (echo, paired) answers our response to it in time."""
        p = self._pending.get(instance) if echo and paired else None
        return p is not None and p[0] == echo and p[1] == paired and now - p[2] <= self.challenge_ttl

    def expire(self, now):
        """Forget responses older than ``challenge_ttl``."""
        for i in [i for i, p in self._pending.items() if now - p[2] > self.challenge_ttl]:
            del self._pending[i]

    # ------------------------------------------------------------ pairing
    def outgoing(self, now):
        """(challenge, echo, paired) for our next control record to the peer."""
        p = self.current
        echo, paired = (p.theirs, p.ours) if p is not None else (0, 0)
        return (self.issue_challenge(now) if self.role == "onboard" else 0), echo, paired

    def in_pairing(self, instance, control):
        """``control`` (a wire.Control of ``instance``) says it belongs to our current pairing."""
        p = self.current
        return (p is not None and instance == p.peer and control.paired == p.theirs
                and control.echo == p.ours)

    def pair(self, instance, ours, theirs, now):
        """Make the pairing with ``instance`` on nonces (ours, theirs); returns (new, previous)."""
        onboard = self.role == "onboard"
        h_o, h_e = (self.instance, instance) if onboard else (instance, self.instance)
        c_o, c_e = (ours, theirs) if onboard else (theirs, ours)
        rx_dir, tx_dir = ("down", "up") if onboard else ("up", "down")
        new = Pairing(instance, ours, theirs, self.keyring.traffic(h_o, h_e, c_o, c_e, rx_dir),
                      self.keyring.traffic(h_o, h_e, c_o, c_e, tx_dir), self.window_size, now)
        old, self.current = self.current, new
        self._challenges.clear()
        self._pending.clear()
        if old is not None:
            self._retired.put(old.rx_sid, None)   # the session, not the instance (module docstring)
        return new, old

    def unpair(self):
        """Forget the pairing (our own instance changed)."""
        self.current = None
