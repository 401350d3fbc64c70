"""Which sender sessions of the peer this endpoint accepts (ROS-free).

A datagram that authenticates under an unseen session id proves only that it was made with the
key at *some* time: it may be a recording from an earlier run of the peer, replayed. Data from
such a session is therefore not delivered until the session answers a fresh challenge: this
endpoint sends a random 64-bit ``challenge`` in a control record, and the session becomes
*confirmed* when one of its authenticated control records echoes it (within ``challenge_ttl``).
Only a live holder of the key can do that. Confirming a new session retires the previous one
(the peer restarted); datagrams of retired sessions are dropped before any cryptography.

Sessions are only ever created for datagrams that authenticated, so forged traffic creates no
state; the tables are bounded (LRU) in any case.
"""
import os
import struct
from collections import OrderedDict, deque

from paced5g_tunnel.replay import ReplayWindow


class PeerSession:
    __slots__ = ("sid", "cipher", "window", "confirmed", "last_seen", "challenge")

    def __init__(self, sid, cipher, window_size, now):
        self.sid = sid
        self.cipher = cipher
        self.window = ReplayWindow(window_size)
        self.confirmed = False
        self.last_seen = now
        self.challenge = 0   # latest challenge this session sent us (we echo it)


def random_u64(rng=os.urandom):
    """A uniformly random non-zero 64-bit integer."""
    while True:
        v = struct.unpack(">Q", rng(8))[0]
        if v:
            return v


class PeerSessions:
    def __init__(self, keyring, direction, window_size=1024, max_pending=8, max_retired=64,
                 challenge_ttl=5.0, challenge_refresh=0.2, rng=os.urandom):
        self.keyring = keyring
        self.direction = direction          # direction of the traffic we receive
        self.window_size = window_size
        self.max_pending = max_pending
        self.max_retired = max_retired
        self.challenge_ttl = challenge_ttl
        self.challenge_refresh = challenge_refresh
        self._rng = rng
        self.current = None                 # the confirmed PeerSession
        self._pending = OrderedDict()       # sid -> PeerSession (authenticated, unconfirmed)
        self._retired = OrderedDict()       # sid -> None
        self._challenges = deque()          # (value, t_issued), newest last

    def is_retired(self, sid):
        return sid in self._retired

    def get(self, sid):
        """The known (current or pending) session ``sid``, or None."""
        if self.current is not None and self.current.sid == sid:
            return self.current
        return self._pending.get(sid)

    def candidate(self, sid, now):
        """A not-yet-stored session object to try an unseen ``sid`` with (derives its key)."""
        return PeerSession(sid, self.keyring.cipher(sid, self.direction), self.window_size, now)

    def admit(self, s):
        """Remember an unseen session after one of its datagrams authenticated."""
        self._pending[s.sid] = s
        while len(self._pending) > self.max_pending:
            self._pending.popitem(last=False)

    def issue_challenge(self, now):
        """The challenge to send now: reused for ``challenge_refresh`` s, then a fresh one."""
        if self._challenges and now - self._challenges[-1][1] < self.challenge_refresh:
            return self._challenges[-1][0]
        v = random_u64(self._rng)
        self._challenges.append((v, now))
        while len(self._challenges) > 64:
            self._challenges.popleft()
        return v

    def echo_valid(self, echo, now):
        if not echo:
            return False
        for v, t in self._challenges:
            if v == echo and now - t <= self.challenge_ttl:
                return True
        return False

    def needs_confirmation(self):
        """True while we have no confirmed peer session or a newer one is waiting."""
        return self.current is None or bool(self._pending)

    def confirm(self, s):
        """Make ``s`` the current session; returns the retired previous one (or None).

        Other sessions still waiting are dropped: the one that answered is the live one."""
        old = self.current
        self._pending.clear()
        s.confirmed = True
        self.current = s
        if old is None or old.sid == s.sid:
            return None
        self._retired[old.sid] = None
        while len(self._retired) > self.max_retired:
            self._retired.popitem(last=False)
        return old

    def expire(self, now, ttl):
        """Forget unconfirmed sessions not heard from for ``ttl`` seconds."""
        for sid in [sid for sid, s in self._pending.items() if now - s.last_seen > ttl]:
            del self._pending[sid]
