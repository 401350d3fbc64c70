# Counters of one direction of the emulated 5G link.
Header header
string direction            # "down" (edge -> onboard) or "up" (onboard -> edge)
string profile
uint64 received             # datagrams received by the emulator
uint64 delivered            # datagrams forwarded (duplicates included)
uint64 dropped_loss         # dropped by the loss model
uint64 dropped_outage       # dropped during a scheduled outage
uint64 duplicated
uint64 reordered            # delivered after a datagram that entered later
float64 delay_mean          # mean applied delay [s]
float64 delay_std           # [s]
float64[] histogram_edges   # delay histogram bin edges [s] (len = len(histogram_counts) + 1)
uint64[] histogram_counts
