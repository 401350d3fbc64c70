"""Counters of one tunnel endpoint, per topic and overall (ROS-free).

``snapshot`` returns plain dicts shaped like paced5g_msgs/TunnelStats and TopicStats, so the
node only copies fields; rates are over the time since the previous snapshot.
"""
from collections import Counter


class TopicCounters:
    __slots__ = ("name", "direction", "messages", "packets", "bytes", "drops", "_last_messages")

    def __init__(self, name, direction):
        self.name = name
        self.direction = direction  # "out" (sent) or "in" (published)
        self.messages = 0
        self.packets = 0
        self.bytes = 0
        self.drops = Counter()
        self._last_messages = 0


class Stats:
    def __init__(self, endpoint, topics):
        """``topics``: iterable of objects with ``id``, ``name``, ``direction``."""
        self.endpoint = endpoint
        self.topics = {t.id: TopicCounters(t.name, t.direction) for t in topics}
        self.drops = Counter()        # drops not tied to a topic, by reason
        self.datagrams = 0            # every datagram handled, accepted or not
        self.control_sent = 0         # keepalive / handshake datagrams
        self.control_received = 0
        self.rebinds = 0
        self.rtt = -1.0               # last keepalive round trip on our own clock [s] (-1: none)
        self._t_last = None

    def drop(self, reason, topic_id=None):
        t = self.topics.get(topic_id) if topic_id is not None else None
        if t is None:
            self.drops[reason] += 1
        else:
            t.drops[reason] += 1

    def topic_drops(self, topic_id, reason):
        """``Reassembler.on_drop`` signature."""
        self.drop(reason, topic_id)

    def total_drops(self):
        return sum(self.drops.values()) + sum(sum(t.drops.values()) for t in self.topics.values())

    def snapshot(self, now, peer="", peer_last_seen=-1.0, reassembly=None):
        """A TunnelStats-shaped dict. ``reassembly``: {topic_id: (pending, bytes)}."""
        dt = None if self._t_last is None else now - self._t_last
        self._t_last = now
        reassembly = reassembly or {}
        topics = []
        for tid in sorted(self.topics):
            t = self.topics[tid]
            rate = (t.messages - t._last_messages) / dt if dt else 0.0
            t._last_messages = t.messages
            pending, held = reassembly.get(tid, (0, 0))
            reasons = sorted(t.drops)
            topics.append({
                "topic": t.name, "direction": t.direction, "messages": t.messages,
                "packets": t.packets, "bytes": t.bytes, "rate": rate,
                "drop_reasons": reasons, "drop_counts": [t.drops[r] for r in reasons],
                "reassembly_pending": pending, "reassembly_bytes": held,
            })
        reasons = sorted(self.drops)
        return {
            "endpoint": self.endpoint, "peer": peer, "peer_last_seen": peer_last_seen,
            "topics": topics, "drop_reasons": reasons, "drop_counts": [self.drops[r] for r in reasons],
        }


def health(snapshot, peer_timeout, insecure=False, arbiter=""):
    """(ok, message, values) of a snapshot, for the node's diagnostic_msgs status.

    Not OK while no authenticated peer has been heard for ``peer_timeout`` [s] (a link down, a
    wrong key), in insecure mode, or onboard while the arbiter is not flying edge commands (the
    failsafe has the drone). ``values`` flattens the counters: ``drops.<reason>`` for the
    link-level drops, ``<topic>.<field>`` and ``<topic>.drops.<reason>`` per topic.
    """
    values = {"peer": snapshot["peer"] or "-", "peer_last_seen": round(snapshot["peer_last_seen"], 3)}
    for r, c in zip(snapshot["drop_reasons"], snapshot["drop_counts"]):
        values["drops." + r] = c
    for t in snapshot["topics"]:
        for k in ("messages", "rate"):
            values["%s.%s" % (t["topic"], k)] = round(t[k], 2) if k == "rate" else t[k]
        for r, c in zip(t["drop_reasons"], t["drop_counts"]):
            values["%s.drops.%s" % (t["topic"], r)] = c
    if arbiter:
        values["arbiter"] = arbiter
    seen = snapshot["peer_last_seen"]
    problems = []
    if seen < 0 or seen > peer_timeout:
        problems.append("no authenticated peer for %s" % ("ever" if seen < 0 else "%.1f s" % seen))
    if insecure:
        problems.append("INSECURE mode")
    if arbiter and arbiter not in ("edge", "unlock", "idle"):
        problems.append("arbiter " + arbiter)
    message = "; ".join(problems) or "peer %s, %.2f s ago" % (values["peer"], seen)
    return not problems, message, values
