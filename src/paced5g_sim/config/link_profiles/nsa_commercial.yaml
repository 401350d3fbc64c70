# A commercial 5G non-standalone network (LTE anchor): ~68 ms closed-loop median in a public
# study (docs/sources.md#delay), heavier tail and bursty losses. Lognormal, 10 ms jitter, slowly varying
# (correlation 0.9 between successive datagrams), Gilbert-Elliott loss: 0.5 % in bursts of 3.
name: nsa_commercial
description: commercial 5G NSA, ~32 ms each way, 10 ms correlated jitter, 0.5 % bursty loss
up: &dir
  delay: {model: lognormal, mean: 0.032, jitter: 0.010, min: 0.018, correlation: 0.9}
  loss: {model: gilbert_elliott, rate: 0.005, mean_burst: 3}
  reorder: false
down: *dir
