# Per-topic counters of one tunnel endpoint.
string topic
string direction           # "out" (subscribed locally, sent) or "in" (received, published)
uint64 messages            # messages sent (out) or published (in)
uint64 packets             # datagrams sent or accepted
uint64 bytes               # wire bytes sent or accepted
float64 rate               # messages per second over the last statistics period [1/s]
string[] drop_reasons      # e.g. "stale", "rate_limit", "decode", "reassembly_timeout"
uint64[] drop_counts
uint32 reassembly_pending  # messages waiting for fragments
uint64 reassembly_bytes    # bytes held for reassembly
