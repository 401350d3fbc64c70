# Statistics of one tunnel endpoint, published periodically.
Header header
string endpoint            # "edge" or "onboard"
string peer                # address:port of the last authenticated sender ("" if none)
float64 peer_last_seen     # seconds since the last authenticated datagram (-1: never)
TopicStats[] topics
# drops that cannot be tied to a topic (authentication, replay, truncation, unknown topic id ...)
string[] drop_reasons
uint64[] drop_counts
