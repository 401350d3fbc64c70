"""Splitting messages into datagram-sized fragments and putting them back (ROS-free).

The receiver holds partial messages for at most ``timeout`` seconds, at most ``max_pending``
of them and at most ``max_bytes`` in total: a lost fragment or a peer sending junk can cost a
bounded amount of memory and nothing else. Every message given up is reported through
``on_drop(topic_id, reason)`` so it is counted, never silently lost.

The bound is on memory, not on payload bytes: fragments are kept in a dict (a fragment count
costs nothing until its fragments arrive; a list of ``count`` slots let an insider's count of
65535 take 512 KiB per partial message, 32 MiB for 64 of them), each is charged its length plus
FRAGMENT_COST and each partial message PARTIAL_COST (measured with tracemalloc: ~100 B and
~300 B), and a count is refused when ``max_message`` could not need it: at most
ceil(max_message / MIN_FRAGMENT), and (count - 1) non-last fragments must fit in max_message.
"""
from collections import OrderedDict

MAX_FRAGMENTS = 0xFFFF
MIN_FRAGMENT = 32      # [B] no non-last fragment is shorter (config: max_datagram >= 128, headers < 96 B)
FRAGMENT_COST = 128    # [B] charged per held fragment on top of its bytes (bytes object, dict slot, key)
PARTIAL_COST = 512     # [B] charged per partial message (its record and dict)


def max_fragments(max_message):
    """The largest fragment count a message of at most ``max_message`` bytes can have."""
    return min(MAX_FRAGMENTS, max(1, -(-int(max_message) // MIN_FRAGMENT)))


def split(payload, fragment_size):
    """``payload`` -> list of chunks of ``fragment_size`` bytes (the last may be shorter)."""
    if fragment_size < 1:
        raise ValueError("fragment size must be positive")
    n = max(1, -(-len(payload) // fragment_size))
    if n > MAX_FRAGMENTS:
        raise ValueError("message of %d bytes needs more than %d fragments" % (len(payload), MAX_FRAGMENTS))
    if n == 1:
        return [payload]
    view = memoryview(payload)
    return [bytes(view[i * fragment_size:(i + 1) * fragment_size]) for i in range(n)]


class _Partial:
    __slots__ = ("topic_id", "count", "parts", "received", "nbytes", "chunk", "t_first")

    def __init__(self, topic_id, count, now):
        self.topic_id = topic_id
        self.count = count
        self.parts = {}     # index -> bytes: memory grows with what arrived, not with the claimed count
        self.received = 0
        self.nbytes = 0
        self.chunk = None   # length of the non-last fragments (all equal)
        self.t_first = now


class Reassembler:
    """Collects fragments keyed by an opaque message key (here: (session, first seq))."""

    def __init__(self, timeout=0.5, max_bytes=1 << 20, max_pending=64, max_message=1 << 16, on_drop=None):
        self.timeout = float(timeout)
        self.max_bytes = int(max_bytes)
        self.max_pending = int(max_pending)
        self.max_message = int(max_message)
        self.max_count = max_fragments(max_message)
        self.on_drop = on_drop or (lambda topic_id, reason: None)
        self._pending = OrderedDict()   # key -> _Partial, oldest first
        self.bytes_held = 0             # memory charged: fragment bytes + FRAGMENT_COST each + PARTIAL_COST each

    def __len__(self):
        return len(self._pending)

    def add(self, key, topic_id, index, count, data, now):
        """Add one fragment. Returns the whole payload when complete, else None.

        Inconsistent fragments drop the message ("bad_fragment"), one bigger than
        ``max_message`` (or a count it could not need) is refused ("too_large"), memory
        pressure evicts the oldest partial message ("reassembly_overflow").
        """
        if not 0 <= index < count:
            self.on_drop(topic_id, "bad_fragment")
            return None
        last = index == count - 1
        if not last and len(data) < MIN_FRAGMENT:
            if key in self._pending:
                self._discard(key, "bad_fragment")
            else:
                self.on_drop(topic_id, "bad_fragment")
            return None
        p = self._pending.get(key)
        if p is None:
            if count > self.max_count or (not last and (count - 1) * len(data) > self.max_message):
                self.on_drop(topic_id, "too_large")
                return None
            p = _Partial(topic_id, count, now)
            self._pending[key] = p
            self.bytes_held += PARTIAL_COST
        elif p.topic_id != topic_id or p.count != count or index in p.parts:
            self._discard(key, "bad_fragment")
            return None
        if not last:
            if p.chunk is None:
                p.chunk = len(data)
            if len(data) != p.chunk:
                self._discard(key, "bad_fragment")
                return None
        if p.nbytes + len(data) > self.max_message:
            self._discard(key, "too_large")
            return None
        p.parts[index] = data
        p.received += 1
        p.nbytes += len(data)
        self.bytes_held += len(data) + FRAGMENT_COST
        if p.received == p.count:
            self._release(key, p)
            return b"".join(p.parts[i] for i in range(p.count))
        self._enforce_bounds(key)
        return None

    def _enforce_bounds(self, keep):
        while (self.bytes_held > self.max_bytes or len(self._pending) > self.max_pending) and self._pending:
            oldest = next(iter(self._pending))
            self._discard(oldest, "reassembly_overflow")
            if oldest == keep:
                break

    def _release(self, key, p):
        del self._pending[key]
        self.bytes_held -= p.nbytes + p.received * FRAGMENT_COST + PARTIAL_COST

    def _discard(self, key, reason):
        p = self._pending.get(key)
        if p is not None:
            self._release(key, p)
            self.on_drop(p.topic_id, reason)

    def expire(self, now):
        """Give up messages whose first fragment is older than ``timeout``."""
        while self._pending:
            key, p = next(iter(self._pending.items()))
            if now - p.t_first < self.timeout:
                break
            self._discard(key, "reassembly_timeout")

    def discard_where(self, predicate, reason):
        """Drop every partial message whose key satisfies ``predicate`` (e.g. a retired session)."""
        for key in [k for k in self._pending if predicate(k)]:
            self._discard(key, reason)

    def pending_by_topic(self):
        """{topic_id: (messages pending, bytes held)} for the statistics."""
        out = {}
        for p in self._pending.values():
            n, b = out.get(p.topic_id, (0, 0))
            out[p.topic_id] = (n + 1, b + p.nbytes)
        return out
