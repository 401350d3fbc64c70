# Closed-loop delay estimate from the command loop-back (paper eq. 5).
# header.stamp: edge time the loop-back sample arrived.
Header header
float64 tau_new      # latest raw sample: arrival time - command stamp [s]
float64 tau_hat      # current estimate [s]
uint64 samples       # samples accepted into the estimate
uint64 rejected      # samples rejected as outliers (e.g. after a link outage)
uint64 cmd_seq       # seq of the command the sample came from
string method        # "cumulative" (eq. 5), "ewma" or "window"
uint64 changes       # delay changes the change detector has followed (restarts of the estimate)
float64 clock_offset # onboard clock - edge clock [s] (PredictedState.clock_offset)
float64 clock_offset_error # [s]
bool clock_synced
