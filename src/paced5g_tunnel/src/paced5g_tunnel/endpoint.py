"""One tunnel endpoint over a real UDP socket, without ROS.

The node hands it serialized messages to send and gets accepted ones back through a handler;
everything between (fragmenting, sealing, the handshake, replay and order checks, reassembly,
decoding, statistics) happens here, so it can be tested with raw bytes on loopback sockets.

Receive path of one datagram, cheapest checks first; every exit but the last is a counted drop:
size -> header -> direction/insecure flags -> retired session -> replay window -> AEAD ->
(control record: handshake) -> session confirmed -> topic known -> latest-only -> reassembly ->
rate limit -> decode -> handler. Nothing in it blocks: the socket is non-blocking and a send
that would block is dropped and counted.

NAT: the onboard endpoint sends to its configured ``peer`` and pings it every
``keepalive_period``; the edge sends to the address it last accepted an authenticated datagram
of the confirmed session from, so it needs one UDP port and no route to the drone. If nothing
authenticated comes back for ``rebind_after`` seconds, the onboard endpoint moves to a new
source port (a stale conntrack entry can blackhole a fixed one, kubernetes/kubernetes#59033).
"""
import logging
import select
import threading
import time
from collections import namedtuple

from paced5g_tunnel import udp, wire
from paced5g_tunnel.config import topic_table_digest
from paced5g_tunnel.crypto import AuthError, Keyring
from paced5g_tunnel.fragment import Reassembler, split
from paced5g_tunnel.policy import LatestOnly, TokenBucket
from paced5g_tunnel.session import PeerSessions, random_u64
from paced5g_tunnel.stats import Stats

Delivery = namedtuple("Delivery", "session number time_ns addr")

_LOG = logging.getLogger("paced5g_tunnel")
_DRAIN_MAX = 512          # datagrams read per wake-up before timers get a look in
_PENDING_TTL = 10.0       # [s] forget an unconfirmed peer session not heard from this long
_CHALLENGE_RATE = 20.0    # [1/s] challenges sent to unconfirmed sessions (bounds reflection)
_UNDECODABLE = object()   # a codec's failure (a decoded message may be anything, even None)


class Endpoint:
    def __init__(self, cfg, psk, handler=None, codecs=None, clock=time.monotonic, wall_ns=time.time_ns,
                 log=None):
        """``cfg``: TunnelConfig; ``psk``: 32-byte key (None only with ``cfg.insecure``);
        ``handler(topic, obj, payload, delivery)`` gets accepted messages (return False if it
        did not publish); ``codecs``: {topic_id: object with ``decode(bytes)``}."""
        if psk is None and not cfg.insecure:
            raise ValueError("no key: refusing to run without encryption unless insecure is set")
        self.cfg = cfg
        self.role = cfg.role
        self.clock = clock
        self.wall_ns = wall_ns
        self.log = log or _LOG
        self.handler = handler or (lambda topic, obj, payload, delivery: None)
        self.codecs = dict(codecs or {})
        self.keyring = Keyring(None if cfg.insecure else psk)
        onboard = cfg.role == "onboard"
        self._tx_dir, self._rx_dir = ("up", "down") if onboard else ("down", "up")
        insecure = wire.FLAG_INSECURE if cfg.insecure else 0
        self._tx_flags = (wire.FLAG_UP if onboard else 0) | insecure
        self._rx_flags = (0 if onboard else wire.FLAG_UP) | insecure
        self._min_len = wire.HEADER_LEN + self.keyring.overhead
        self.topics = {t.id: t for t in cfg.topics}
        self._in = {t.id: t for t in cfg.topics if t.direction == "in"}
        self._latest = {t.id: LatestOnly(t.latest_only) for t in cfg.topics}
        self._limit = {t.id: TokenBucket(t.rate_limit) for t in cfg.topics}
        self.digest = topic_table_digest(cfg.topics, cfg.role)
        self.stats = Stats(cfg.role, cfg.topics)
        self.reasm = Reassembler(cfg.reassembly_timeout, cfg.reassembly_max_bytes, cfg.reassembly_max_pending,
                                 cfg.max_message, on_drop=self.stats.topic_drops)
        self.sessions = PeerSessions(self.keyring, self._rx_dir, cfg.replay_window)
        self._challenge_budget = TokenBucket(_CHALLENGE_RATE, burst=5)
        self._rx_lock = threading.RLock()      # receive path, timers and snapshots
        self._tx_lock = threading.Lock()       # sequence numbers and the socket's send side
        self._tx_session = 0
        self._tx_seq = 0
        self._tx_cipher = None
        self._new_tx_session()
        self._peer_challenge = 0               # latest challenge the peer sent us
        self._last_echoed = 0
        self._mismatch_logged = False
        now = clock()
        self.peer_addr = None
        self.peer_last_seen = None
        self._last_keepalive = None
        self._last_rebind = now
        self._family = 0                       # any; the onboard endpoint takes its peer's
        if onboard:
            self.peer_addr, self._family = udp.resolve(cfg.peer)
        self.sock = udp.open_socket(cfg.listen, self._family, cfg.socket_buffer)
        self._stop = threading.Event()
        self._thread = None

    # ------------------------------------------------------------------ sockets
    @property
    def address(self):
        """The bound (host, port)."""
        return self.sock.getsockname()[:2]

    def rebind(self):
        """Move to a new ephemeral source port (onboard; see the module docstring)."""
        host = self.cfg.listen[0]
        new = udp.open_socket((host, 0), self._family, self.cfg.socket_buffer)
        with self._tx_lock:
            old, self.sock = self.sock, new
        old.close()
        self.stats.rebinds += 1
        self._last_rebind = self.clock()
        self.log.warning("tunnel: no authenticated reply for %.1f s, moved to source port %d",
                         self.cfg.rebind_after, self.address[1])

    # ------------------------------------------------------------------ sending
    def _new_tx_session(self):
        self._tx_session = random_u64()
        self._tx_seq = 0
        self._tx_cipher = self.keyring.cipher(self._tx_session, self._tx_dir)

    def send(self, topic_id, payload, now=None):
        """Send one serialized message on an ``out`` topic. Returns True if it went out.

        Thread-safe (rospy calls it from one thread per connection); never blocks on the network.
        """
        t = self.stats.topics.get(topic_id)
        if t is None or self.topics[topic_id].direction != "out":
            raise KeyError("topic id %r is not an 'out' topic" % (topic_id,))
        with self._tx_lock:
            now = self.clock() if now is None else now
            if not self._limit[topic_id].allow(now):
                t.drops["rate_limit"] += 1
                return False
            addr = self.peer_addr
            if addr is None:
                t.drops["no_peer"] += 1
                return False
            if len(payload) > self.cfg.max_message:
                t.drops["too_large"] += 1
                return False
            sent = self._send_locked(topic_id, split(payload, self.cfg.fragment_size), addr, t)
            if sent:
                t.messages += 1
            return sent

    def count_out_drop(self, topic_id, reason):
        """Count a message on an ``out`` topic that the caller refused to send."""
        with self._tx_lock:
            self.stats.drop(reason, topic_id)

    def _send_locked(self, topic_id, chunks, addr, counters):
        n = len(chunks)
        if self._tx_seq + n >= wire.SEQ_MAX:
            self._new_tx_session()   # 2^64 datagrams: never in practice, but never wrap a nonce
        seq0 = self._tx_seq + 1
        self._tx_seq += n
        flags = self._tx_flags | (wire.FLAG_CONTROL if topic_id == wire.CONTROL_TOPIC else 0)
        t_ns = self.wall_ns()
        sid, cipher, sock = self._tx_session, self._tx_cipher, self.sock
        for i, chunk in enumerate(chunks):
            hdr = wire.pack_header(flags, topic_id, i, n, sid, seq0 + i, t_ns)
            dgram = hdr + cipher.seal(seq0 + i, hdr, chunk)
            try:
                sock.sendto(dgram, addr)
            except OSError:  # would block, unreachable, closed by a rebind: count, never wait
                if counters is not None:
                    counters.drops["send_error"] += 1
                else:
                    self.stats.drops["send_error"] += 1
                return False
            if counters is not None:
                counters.packets += 1
                counters.bytes += len(dgram)
        return True

    def _send_control(self, addr, reply_requested, echo, echo_time=0, now=None):
        now = self.clock() if now is None else now
        challenge = self.sessions.issue_challenge(now) if self.sessions.needs_confirmation() else 0
        body = wire.pack_control(reply_requested, self.digest, challenge, echo, echo_time)
        with self._tx_lock:
            ok = self._send_locked(wire.CONTROL_TOPIC, [body], addr, None)
        if ok:
            self.stats.control_sent += 1
            if echo:
                self._last_echoed = echo

    # ------------------------------------------------------------------ receiving
    def handle_datagram(self, data, addr, now=None):
        """Process one received datagram. Never raises; every rejection is counted."""
        now = self.clock() if now is None else now
        with self._rx_lock:
            try:
                self._handle(data, addr, now)
            except Exception:  # a bug, not an input: keep running, count it, say where
                self.stats.drops["internal_error"] += 1
                self.log.exception("tunnel: internal error on a datagram from %s", udp.format_address(addr))

    def _handle(self, data, addr, now):
        opened = self._open(data, now)
        if opened is None:
            return
        s, h, body = opened
        if h.flags & wire.FLAG_CONTROL:
            self._on_control(s, h, body, addr, now)
            return
        if not s.confirmed:
            self.stats.drops["unconfirmed_session"] += 1
            self._challenge(s, addr, now)
            return
        self._heard_from(addr, now)
        self._deliver(s.sid, h, body, len(data), addr, now)

    def _open(self, data, now):
        """(session, header, plaintext) of an authentic, fresh datagram; None after a counted drop.

        The order is the cost order: length and header before any session lookup, the replay
        window before the AEAD, and a session enters the table only once a datagram of it opened.
        """
        st = self.stats
        st.datagrams += 1
        if len(data) > self.cfg.max_datagram:
            st.drops["oversized"] += 1
            return None
        try:
            h = wire.unpack_header(data)
        except wire.HeaderError as e:
            st.drops[e.reason] += 1
            return None
        if h.flags & (wire.FLAG_UP | wire.FLAG_INSECURE) != self._rx_flags:
            diff = (h.flags ^ self._rx_flags) & wire.FLAG_INSECURE
            st.drops["insecure_mismatch" if diff else "wrong_direction"] += 1
            return None
        if len(data) < self._min_len:
            st.drops["truncated"] += 1
            return None
        sessions = self.sessions
        if sessions.is_retired(h.session):
            st.drops["old_session"] += 1
            return None
        s = sessions.get(h.session)
        fresh = s is None
        if fresh:
            s = sessions.candidate(h.session, now)
        elif not s.window.check(h.seq):
            st.drops["replay"] += 1
            return None
        try:
            body = s.cipher.open(h.seq, data[:wire.HEADER_LEN], data[wire.HEADER_LEN:])
        except AuthError:
            st.drops["auth"] += 1
            return None
        s.window.update(h.seq)
        s.last_seen = now
        if fresh:
            sessions.admit(s)
        return s, h, body

    def _deliver(self, sid, h, body, size, addr, now):
        """A data fragment of the confirmed session: reassemble, police, decode, hand over."""
        topic = self._in.get(h.topic_id)
        if topic is None:
            self.stats.drops["unknown_topic"] += 1
            return
        tc = self.stats.topics[h.topic_id]
        number = h.seq - h.frag_index
        latest = self._latest[h.topic_id]
        if latest.is_stale(number):
            tc.drops["stale"] += 1
            return
        tc.packets += 1
        tc.bytes += size
        payload = body
        if h.frag_count > 1:
            payload = self.reasm.add((sid, number), h.topic_id, h.frag_index, h.frag_count, body, now)
            if payload is None:
                return
            if latest.is_stale(number):   # a newer message completed first
                tc.drops["stale"] += 1
                return
        if not self._limit[h.topic_id].allow(now):
            tc.drops["rate_limit"] += 1
            return
        obj = self._decode(h.topic_id, payload, tc)
        if obj is _UNDECODABLE:
            return
        latest.delivered(number)
        try:
            published = self.handler(topic, obj, payload, Delivery(sid, number, h.time_ns, addr))
        except Exception:
            tc.drops["handler_error"] += 1
            self.log.exception("tunnel: handler failed on %s", topic.name)
            return
        if published is not False:
            tc.messages += 1

    def _decode(self, topic_id, payload, counters):
        """The message object (the raw bytes without a codec); _UNDECODABLE after a counted drop."""
        codec = self.codecs.get(topic_id)
        if codec is None:
            return payload
        try:
            return codec.decode(payload)
        except Exception:  # genpy raises several types for malformed buffers
            counters.drops["decode"] += 1
            return _UNDECODABLE

    def _on_control(self, s, h, body, addr, now):
        st = self.stats
        try:
            c = wire.unpack_control(body)
        except wire.HeaderError as e:
            st.drops[e.reason] += 1
            return
        if c.digest != self.digest:
            st.drops["config_mismatch"] += 1
            if not self._mismatch_logged:
                self._mismatch_logged = True
                self.log.error("tunnel: the peer at %s has a different topic table (ids, names, types or "
                               "directions differ); refusing its traffic", udp.format_address(addr))
            return
        st.control_received += 1
        if c.challenge:
            s.challenge = c.challenge
            self._peer_challenge = c.challenge
        if not s.confirmed:
            if not self.sessions.echo_valid(c.echo, now):
                self._challenge(s, addr, now)
                return
            old = self.sessions.confirm(s)
            self._new_peer_session(s, old, addr)
        self._heard_from(addr, now)
        if c.echo_time and not c.reply_requested:
            st.rtt = (self.wall_ns() - c.echo_time) * 1e-9
        if c.reply_requested or (c.challenge and c.challenge != self._last_echoed):
            self._send_control(addr, False, self._peer_challenge, h.time_ns, now)

    def _challenge(self, s, addr, now):
        """Ask an unconfirmed session to prove it is live (rate-limited: it may be a replay)."""
        if self._challenge_budget.allow(now):
            self._send_control(addr, False, s.challenge or self._peer_challenge, 0, now)

    def _new_peer_session(self, s, old, addr):
        for latest in self._latest.values():
            latest.reset()
        if old is not None:
            self.reasm.discard_where(lambda key: key[0] == old.sid, "session_retired")
        self.log.info("tunnel: %s peer session %016x confirmed from %s%s", self.role, s.sid,
                      udp.format_address(addr), " (replaces %016x)" % old.sid if old is not None else "")

    def _heard_from(self, addr, now):
        self.peer_last_seen = now
        if self.role == "edge" and addr != self.peer_addr:
            if self.peer_addr is not None:
                self.log.info("tunnel: peer moved from %s to %s", udp.format_address(self.peer_addr),
                              udp.format_address(addr))
            self.peer_addr = addr

    # ------------------------------------------------------------------ timers
    def tick(self, now=None):
        """Periodic work: reassembly timeouts, keepalives, the onboard re-bind."""
        now = self.clock() if now is None else now
        with self._rx_lock:
            self.reasm.expire(now)
            self.sessions.expire(now, _PENDING_TTL)
            if self.role != "onboard":
                return
            if self._last_keepalive is None or now - self._last_keepalive >= self.cfg.keepalive_period:
                self._last_keepalive = now
                self._send_control(self.peer_addr, True, self._peer_challenge, 0, now)
            last = self._last_rebind if self.peer_last_seen is None else max(self.peer_last_seen, self._last_rebind)
            if self.cfg.rebind_after > 0 and self.cfg.listen[1] == 0 and now - last > self.cfg.rebind_after:
                try:
                    self.peer_addr, _ = udp.resolve(self.cfg.peer)   # the edge may have moved too
                except OSError as e:
                    self.log.warning("tunnel: cannot resolve the peer %s: %s", self.cfg.peer[0], e)
                self.rebind()

    def snapshot(self, now=None):
        """TunnelStats-shaped dict (see stats.py)."""
        now = self.clock() if now is None else now
        with self._rx_lock:
            confirmed = self.sessions.current is not None
            seen = -1.0 if self.peer_last_seen is None else now - self.peer_last_seen
            peer = udp.format_address(self.peer_addr) if confirmed else ""
            return self.stats.snapshot(now, peer, seen, self.reasm.pending_by_topic())

    # ------------------------------------------------------------------ the receive thread
    def poll(self, timeout):
        """Wait up to ``timeout`` s for datagrams and handle what arrived."""
        sock = self.sock
        try:
            ready, _, _ = select.select([sock], [], [], timeout)
        except (OSError, ValueError):  # closed by a rebind or by close()
            return 0
        if not ready:
            return 0
        n = 0
        bufsize = self.cfg.max_datagram + 1   # one more byte: an oversized datagram shows as such
        while n < _DRAIN_MAX:
            try:
                data, addr = sock.recvfrom(bufsize)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.stats.drops["recv_error"] += 1
                break
            self.handle_datagram(data, addr)
            n += 1
        return n

    def run(self):
        period = min(0.05, self.cfg.keepalive_period / 4.0)
        next_tick = self.clock()
        while not self._stop.is_set():
            self.poll(max(0.0, next_tick - self.clock()))
            now = self.clock()
            if now >= next_tick:
                try:
                    self.tick(now)
                except Exception:
                    self.stats.drops["internal_error"] += 1
                    self.log.exception("tunnel: timer work failed")
                next_tick = now + period

    def start(self):
        self._thread = threading.Thread(target=self.run, name="udp_tunnel_%s" % self.role, daemon=True)
        self._thread.start()
        return self

    def close(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.sock.close()
