"""One tunnel endpoint over a real UDP socket, without ROS.

The node hands it serialized messages to send and gets accepted ones back through a handler;
everything between (fragmenting, sealing, the handshake, replay and order checks, reassembly,
decoding, statistics) happens here, so it can be tested with raw bytes on loopback sockets.

Receive path of one datagram, cheapest checks first; every exit but the last is a counted drop:
size -> header -> direction/insecure flags -> session known (data: the current pairing's
traffic session, else dropped before any cryptography) -> replay window -> AEAD -> (control
record: handshake) -> topic known -> latest-only -> onboard: transit age (freshness.LinkClock)
-> reassembly -> rate limit -> decode -> handler. Nothing in it blocks: the socket is
non-blocking and a send that would block is dropped and counted.

``poll`` handles the pairing's datagrams as it reads them (*urgent*), and at most ``_DEFER_MAX``
others per wake-up after them (a control record, or data copying the pairing's session id, costs
an AEAD open); the rest are shed (``shed``) at the cost of reading them. Urgent is what carries the pairing's clear-text
ids *and* comes from the peer's address (edge: ``peer_addr``; onboard: its configured peer),
and of it at most ``_URGENT_CONTROL`` control records per wake-up (the pairing sends two a
second), until ``_URGENT_FAILS`` of them failed authentication in this wake-up: ids copied off
the wire alone buy a forgery no precedence, and a forger who also spoofs the peer's address
gets a few.

Addresses: the onboard endpoint sends to its configured ``peer`` only (never to where a datagram
came from) and pings it every ``keepalive_period``. The edge sends live traffic only to the
address of the last authenticated datagram of the pairing that advanced its session's window
(so it needs one UDP port and no route to the drone, and a replayed or relayed datagram never
moves it), and its handshake responses, which carry nothing live, to their request's source,
within a budget per source address. If nothing authenticated comes back for ``rebind_after``
seconds, the onboard endpoint moves to a new source port (a stale conntrack entry can blackhole
a fixed one, kubernetes/kubernetes#59033).
"""
import logging
import select
import threading
import time
from collections import OrderedDict, namedtuple

from paced5g_tunnel import udp, wire
from paced5g_tunnel.config import topic_table_digest
from paced5g_tunnel.crypto import AuthError, Keyring
from paced5g_tunnel.fragment import Reassembler, split
from paced5g_tunnel.freshness import NO_CLOCK, TOO_OLD, FreshnessParams, LinkClock
from paced5g_tunnel.policy import LatestOnly, TokenBucket
from paced5g_tunnel.session import Handshake, random_u64
from paced5g_tunnel.stats import Stats

Delivery = namedtuple("Delivery", "session number time_ns addr")

_LOG = logging.getLogger("paced5g_tunnel")
_DRAIN_MAX = 512          # datagrams read per wake-up before timers get a look in
_DEFER_MAX = 64           # datagrams outside the pairing handled per wake-up (the rest: shed)
_RESPONSE_RATE = 10.0     # [1/s] handshake responses per source address (edge; no amplification)
_RESPONSE_BURST = 5.0
_MAX_SOURCES = 1024       # source addresses with a response budget (LRU)
_STALE_CONTROL = 1.0      # [s] edge: an unpaired record this much older than the newest one from its
                          # source is not answered (a recording; the live drone's are the newest)
_SOURCE_MEMORY = 10.0     # [s] ... a source's newest time is forgotten this long after it last rose
_URGENT_CONTROL = 2       # the pairing's control records handled at once per wake-up (then: deferred)
_URGENT_FAILS = 4         # failed authentications among urgent datagrams that end urgency in a wake-up
_EARLY_PING_GAP = 0.1     # [s] onboard: out-of-schedule pings (after a too_old) at most this often
_UNDECODABLE = object()   # a codec's failure (a decoded message may be anything, even None)
_FLAGS_DIR = wire.FLAG_UP | wire.FLAG_INSECURE   # (module constants: the receive path reads them per datagram)
_FLAG_CONTROL = wire.FLAG_CONTROL
_HEADER_LEN = wire.HEADER_LEN


class _Source:
    """What the edge remembers of one source address outside the pairing: its response budget,
    and the newest authenticated send time of its unpaired records. Recordings of earlier runs
    (replayed from the drone's own address: a spoofed source, or an edge that restarted) carry
    older times than the live drone's records, and none can be made newer without the key, so
    once the live drone has been heard from there, they are refused without spending its budget."""

    __slots__ = ("budget", "newest", "raised")

    def __init__(self):
        self.budget = TokenBucket(_RESPONSE_RATE, burst=_RESPONSE_BURST)
        self.newest = None        # [ns] sender time of the newest unpaired record from here
        self.raised = 0.0         # [s] our clock when it last rose

    def fresh(self, time_ns, now):
        """False for a record more than ``_STALE_CONTROL`` older than the newest from here (as long
        as that rose within ``_SOURCE_MEMORY``: a drone whose clock stepped back waits that long)."""
        if self.newest is not None and now - self.raised <= _SOURCE_MEMORY:
            if time_ns < self.newest - int(_STALE_CONTROL * 1e9):
                return False
            if time_ns <= self.newest:
                return True
        self.newest, self.raised = time_ns, now
        return True


class Endpoint:
    def __init__(self, cfg, psk, handler=None, codecs=None, clock=time.monotonic, wall_ns=time.time_ns,
                 log=None):
        """``cfg``: TunnelConfig; ``psk``: 32-byte key (None only with ``cfg.insecure``);
        ``handler(topic, obj, payload, delivery)`` gets accepted messages (return False if it
        did not publish); ``codecs``: {topic_id: object with ``decode(bytes)``}; ``clock``: the
        monotonic clock [s], ``wall_ns``: the wall clock [ns] stamped into every header."""
        if psk is None and not cfg.insecure:
            raise ValueError("no key: refusing to run without encryption unless insecure is set")
        self.cfg = cfg
        self.role = cfg.role
        self.clock = clock
        self.wall_ns = wall_ns
        self.log = log or _LOG
        self.handler = handler or (lambda topic, obj, payload, delivery: None)
        self.codecs = dict(codecs or {})
        self.keyring = Keyring(None if cfg.insecure else psk, cfg.link)
        onboard = cfg.role == "onboard"
        self._tx_dir, self._rx_dir = ("up", "down") if onboard else ("down", "up")
        insecure = wire.FLAG_INSECURE if cfg.insecure else 0
        self._tx_flags = (wire.FLAG_UP if onboard else 0) | insecure
        self._rx_flags = (0 if onboard else wire.FLAG_UP) | insecure
        self._min_len = wire.HEADER_LEN + self.keyring.overhead
        self._max_len = cfg.max_datagram
        self.topics = {t.id: t for t in cfg.topics}
        self._in = {t.id: t for t in cfg.topics if t.direction == "in"}
        self._latest = {t.id: LatestOnly(t.latest_only) for t in cfg.topics}
        self._limit = {t.id: TokenBucket(t.rate_limit) for t in cfg.topics}
        self.digest = topic_table_digest(cfg.topics, cfg.role)
        self.stats = Stats(cfg.role, cfg.topics)
        # the receive path's per-topic state in one lookup: (spec, counters, latest-only, rate limit)
        self._rx_topics = {i: (t, self.stats.topics[i], self._latest[i], self._limit[i]) for i, t in self._in.items()}
        self.reasm = Reassembler(cfg.reassembly_timeout, cfg.reassembly_max_bytes, cfg.reassembly_max_pending,
                                 cfg.max_message, on_drop=self.stats.topic_drops)
        self._tx_control = self.keyring.control(self._tx_dir)
        self._rx_control = self.keyring.control(self._rx_dir)
        self._rx_lock = threading.RLock()      # receive path, timers and snapshots
        self._tx_lock = threading.Lock()       # sequence numbers and the socket's send side
        self._new_instance()
        fresh = FreshnessParams.from_dict(cfg.freshness)
        # onboard: the transit check of every delivered message (freshness.LinkClock)
        self.link_clock = LinkClock(fresh) if onboard else None
        self._transit_check = onboard and fresh.enabled
        self._clock_rate = 1.0 + fresh.clock_drift
        self._early_ping = None                # onboard: (time, packets of the topic) at the last early ping
        self._auth_fails = 0                   # failed AEAD opens (poll reads it around urgent datagrams)
        self._sources = OrderedDict()          # edge: source address -> _Source (LRU)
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

    def _new_instance(self):
        """A new random instance id: no pairing, no traffic session (at start; after 2^32 records)."""
        self.instance = random_u64()
        self._ctl_seq = 0
        self._tx_session, self._tx_seq, self._tx_cipher = 0, 0, None
        self._urgent = (None, None)            # header session bytes of the pairing: data, control
        self.sessions = Handshake(self.keyring, self.role, self.instance, self.cfg.replay_window)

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
    def send(self, topic_id, payload, now=None):
        """Send one serialized message on an ``out`` topic. Returns True if it went out.

        Thread-safe (rospy calls it from one thread per connection); never blocks on the network.
        Nothing goes out before a pairing (``no_peer``): there is no traffic key yet.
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
            if addr is None or self._tx_cipher is None:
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

    def _send_locked(self, topic_id, chunks, addr, counters, t_ns=None):
        n = len(chunks)
        control = topic_id == wire.CONTROL_TOPIC
        if control:
            if self._ctl_seq + 1 > wire.CONTROL_SEQ_MAX:
                self._new_instance()   # 2^32 control records: never in practice, but never wrap a nonce
            self._ctl_seq += 1
            seq0, sid, cipher = self._ctl_seq, self.instance, self._tx_control
        else:
            if self._tx_seq + n >= wire.SEQ_MAX:   # 2^64 datagrams: never; no traffic until a new pairing
                self._tx_cipher = None
                return False
            seq0, sid, cipher = self._tx_seq + 1, self._tx_session, self._tx_cipher
            self._tx_seq += n
        flags = self._tx_flags | (wire.FLAG_CONTROL if control else 0)
        t_ns = self.wall_ns() if t_ns is None else t_ns
        sock = self.sock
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

    def _send_control(self, addr, reply_requested, echo_time=0, now=None, fields=None):
        """A control record to ``addr``: ``fields`` (challenge, echo, paired), by default ours
        towards the peer (Handshake.outgoing)."""
        now = self.clock() if now is None else now
        challenge, echo, paired = fields or self.sessions.outgoing(now)
        body = wire.pack_control(reply_requested, self.digest, challenge, echo, echo_time, paired)
        with self._tx_lock:
            t_ns = self.wall_ns()
            ok = self._send_locked(wire.CONTROL_TOPIC, [body], addr, None, t_ns)
        if ok:
            self.stats.control_sent += 1
            if reply_requested and self.link_clock is not None:
                self.link_clock.ping_sent(t_ns, now)

    # ------------------------------------------------------------------ receiving
    def handle_datagram(self, data, addr, now=None):
        """Process one received datagram. Never raises; every rejection is counted."""
        with self._rx_lock:
            self._guarded(data, addr, now)

    def _guarded(self, data, addr, now=None):
        """handle_datagram with the receive lock held."""
        try:
            self._handle(data, addr, self.clock() if now is None else now)
        except Exception:  # a bug, not an input: keep running, count it, say where
            self.stats.drops["internal_error"] += 1
            self.log.exception("tunnel: internal error on a datagram from %s", udp.format_address(addr))

    def _handle(self, data, addr, now):
        opened = self._open(data, now)
        if opened is None:
            return
        h, body, advanced = opened
        if h.flags & _FLAG_CONTROL:
            self._on_control(h, body, addr, now, advanced)
            return
        self.peer_last_seen = now                        # _heard_from, inlined for every datagram
        if advanced and addr != self.peer_addr and self.role == "edge":
            self._heard_from(addr, now, advanced)
        self._deliver(h, body, len(data), addr, now)

    def _open(self, data, now):
        """(header, plaintext, advanced) of an authentic, fresh datagram; None after a counted drop.

        The order is the cost order: length and header before any session lookup, and the
        session and replay window before the AEAD. Data of any session but the current pairing's
        costs no cryptography at all; a control record costs one AEAD open under the control key
        (no key derivation), and its instance's window is stored only once one opened.
        ``advanced``: it raised its session's highest sequence number (may move the peer address).
        """
        st = self.stats
        st.datagrams += 1
        if len(data) > self._max_len:
            st.drops["oversized"] += 1
            return None
        try:
            h = wire.unpack_header(data)
        except wire.HeaderError as e:
            st.drops[e.reason] += 1
            return None
        flags = h.flags
        if flags & _FLAGS_DIR != self._rx_flags:
            diff = (flags ^ self._rx_flags) & wire.FLAG_INSECURE
            st.drops["insecure_mismatch" if diff else "wrong_direction"] += 1
            return None
        if len(data) < self._min_len:
            st.drops["truncated"] += 1
            return None
        hs = self.sessions
        if flags & _FLAG_CONTROL:
            w = hs.window(h.session)
            cipher = self._rx_control
        else:
            p = hs.current
            if p is None or h.session != p.rx_sid:
                st.drops["old_session" if hs.is_retired(h.session) else "unknown_session"] += 1
                return None
            w, cipher = p.window, p.rx_cipher
        if w is not None and not w.check(h.seq):
            st.drops["replay"] += 1
            return None
        try:
            body = cipher.open(h.seq, data[:_HEADER_LEN], data[_HEADER_LEN:])
        except AuthError:
            st.drops["auth"] += 1
            self._auth_fails += 1
            return None
        if w is None:
            w = hs.remember(h.session)
        advanced = h.seq > w.top
        w.update(h.seq)
        return h, body, advanced

    def _deliver(self, h, body, size, addr, now):
        """A data fragment of the current pairing: reassemble, police, decode, hand over."""
        rx = self._rx_topics.get(h.topic_id)
        if rx is None:
            self.stats.drops["unknown_topic"] += 1
            return
        topic, tc, latest, limit = rx
        number = h.seq - h.frag_index
        if latest.is_stale(number):
            tc.drops["stale"] += 1
            return
        if self._transit_check:   # LinkClock.verdict, inlined: this runs for every command
            cutoff = self.link_clock.cutoff
            if cutoff is None or now * self._clock_rate + cutoff > h.time_ns * 1e-9:
                if cutoff is None:
                    tc.drops[NO_CLOCK] += 1
                else:
                    tc.drops[TOO_OLD] += 1
                    self._early_ping_after_too_old(tc, now)
                return
        tc.packets += 1
        tc.bytes += size
        payload = body
        sid = h.session
        if h.frag_count > 1:
            payload = self.reasm.add((sid, number), h.topic_id, h.frag_index, h.frag_count, body, now)
            if payload is None:
                return
            if latest.is_stale(number):   # a newer message completed first
                tc.drops["stale"] += 1
                return
        if not limit.allow(now):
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

    def _on_control(self, h, body, addr, now, advanced):
        """The handshake (session.py) and keepalives. Every record is either acted on
        (``control_received``) or a counted drop."""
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
        hs, inst = self.sessions, h.session
        if hs.in_pairing(inst, c):
            st.control_received += 1
            self._heard_from(addr, now, advanced)
            self._clock_sample(h, c, now)
            if c.reply_requested:
                self._send_control(self.peer_addr, False, h.time_ns, now)
            return
        if self.role == "onboard":
            if not (c.challenge and c.echo and not c.paired and hs.challenge_valid(c.echo, now)):
                st.drops["unpaired_control"] += 1   # an old edge instance, a replay, a relayed response
            elif self._pairing_live(now):
                st.drops["unpaired_control"] += 1   # another edge answering while ours does
            else:
                st.control_received += 1
                self._pair(inst, c.echo, c.challenge, h.seq, addr, now)
                self._clock_sample(h, c, now)
                self._send_control(self.peer_addr, True, 0, now)   # the confirmation
            return
        if hs.confirms(inst, c.echo, c.paired, now):
            if self._pairing_live(now):
                st.drops["unpaired_control"] += 1   # confirmed again by its next ping, once ours is quiet
                return
            st.control_received += 1
            self._pair(inst, c.echo, c.paired, h.seq, addr, now)
            if c.reply_requested:
                self._send_control(self.peer_addr, False, h.time_ns, now)
            return
        if not c.challenge:
            st.drops["unpaired_control"] += 1
            return
        src = self._source(addr)
        if not src.fresh(h.time_ns, now):
            st.drops["stale_control"] += 1
            return
        if not src.budget.allow(now):
            st.drops["response_budget"] += 1
            return
        st.control_received += 1
        c_edge, c_onboard = hs.respond(inst, c.challenge, now)   # echo_time: a live answer is a clock sample too
        self._send_control(addr, False, h.time_ns, now, fields=(c_edge, c_onboard, 0))

    def _pairing_live(self, now):
        """The current pairing's peer was heard within two keepalive periods: a handshake with
        another instance (or with new nonces) is ignored meanwhile, so a response or confirmation
        relayed from a second live process holding the key cannot take the link away."""
        return (self.sessions.current is not None and self.peer_last_seen is not None
                and now - self.peer_last_seen < 2.0 * self.cfg.keepalive_period)

    def _clock_sample(self, h, c, now):
        """Onboard: an authentic live answer to one of our pings gives the edge clock and the RTT."""
        lc = self.link_clock
        if c.echo_time and lc is not None:
            steps = lc.steps
            rtt = lc.answer(c.echo_time, h.time_ns, now)
            if rtt is not None:
                self.stats.rtt = rtt
                if lc.steps != steps:
                    self.log.warning("tunnel: the edge clock stepped (its offset left the interval of the "
                                     "earlier pings); the transit bound restarts from this ping")

    def _early_ping_after_too_old(self, tc, now):
        """Onboard: the first ``too_old`` after fresh messages on a topic may be a step of the edge
        clock (the bound then refuses everything until the next ping shows it): ping now rather
        than at the next keepalive, so the bound follows in one round trip, within the failsafe's
        timeout. At most once per ``_EARLY_PING_GAP``, and not again until something passed."""
        last = self._early_ping
        if last is not None and (now - last[0] < _EARLY_PING_GAP or last[1] == tc.packets):
            return
        self._early_ping = (now, tc.packets)
        self._send_control(self.peer_addr, True, 0, now)

    def _source(self, addr):
        """The state of one source address at the edge (LRU: the quiet ones are forgotten)."""
        src = self._sources.get(addr)
        if src is None:
            src = self._sources[addr] = _Source()
            while len(self._sources) > _MAX_SOURCES:
                self._sources.popitem(last=False)
        else:
            self._sources.move_to_end(addr)
        return src

    def _pair(self, inst, ours, theirs, seq, addr, now):
        """A new pairing with the live instance ``inst``: new traffic sessions both ways."""
        new, old = self.sessions.pair(inst, ours, theirs, now)
        self.sessions.window(inst).seal_through(seq)
        with self._tx_lock:
            self._tx_session, self._tx_cipher, self._tx_seq = new.tx_sid, new.tx_cipher, 0
        self._urgent = (new.rx_sid.to_bytes(8, "big"), inst.to_bytes(8, "big"))
        for latest in self._latest.values():
            latest.reset()
        if old is not None:
            self.reasm.discard_where(lambda key: key[0] == old.rx_sid, "session_retired")
        if self.link_clock is not None and (old is None or old.peer != inst):
            self.link_clock.reset()
        if self.role == "edge":
            self.peer_addr = addr
        self.peer_last_seen = now
        self.log.info("tunnel: %s paired with peer instance %016x at %s%s", self.role, inst,
                      udp.format_address(addr), " (replaces %016x)" % old.peer if old is not None else "")

    def _heard_from(self, addr, now, advanced):
        self.peer_last_seen = now
        if self.role == "edge" and advanced and addr != self.peer_addr:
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
            self.sessions.expire(now)
            if self.role != "onboard":
                return
            if self._last_keepalive is None or now - self._last_keepalive >= self.cfg.keepalive_period:
                self._last_keepalive = now
                self._send_control(self.peer_addr, True, 0, now)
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
            paired = self.sessions.current is not None
            seen = -1.0 if self.peer_last_seen is None else now - self.peer_last_seen
            peer = udp.format_address(self.peer_addr) if paired else ""
            return self.stats.snapshot(now, peer, seen, self.reasm.pending_by_topic())

    # ------------------------------------------------------------------ the receive thread
    def poll(self, timeout):
        """Wait up to ``timeout`` s for datagrams and handle what arrived: the pairing's at once,
        at most ``_DEFER_MAX`` others (control records of other instances after the pairing's),
        the rest shed."""
        sock = self.sock
        try:
            ready, _, _ = select.select([sock], [], [], timeout)
        except (OSError, ValueError):  # closed by a rebind or by close()
            return 0
        if not ready:
            return 0
        n = others = 0
        deferred = []
        data_sid, ctl_sid = self._urgent
        peer = self.peer_addr
        ctl_left, urgent = _URGENT_CONTROL, True
        fails_limit = self._auth_fails + _URGENT_FAILS   # only urgent ones are opened in the loop
        bufsize = self.cfg.max_datagram + 1   # one more byte: an oversized datagram shows as such
        recv, handle, stats = sock.recvfrom, self._guarded, self.stats
        with self._rx_lock:                   # once per wake-up, not per datagram
            while n < _DRAIN_MAX:
                try:
                    data, addr = recv(bufsize)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    stats.drops["recv_error"] += 1
                    break
                n += 1
                sid = data[10:18]
                if urgent and addr == peer and (sid == data_sid or (sid == ctl_sid and ctl_left)):
                    if sid != data_sid:
                        ctl_left -= 1
                    handle(data, addr)        # the pairing's, from its address: at once
                    if self._auth_fails >= fails_limit:
                        urgent = False
                    continue
                others += 1
                if others > _DEFER_MAX:       # behind a flood: shed without a look
                    stats.datagrams += 1
                    stats.drops["shed"] += 1
                else:
                    deferred.append((data, addr))   # after the urgent ones: a forgery may cost an AEAD open
            for data, addr in deferred:       # (or a pairing's datagram from elsewhere: a roaming drone)
                handle(data, addr)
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
