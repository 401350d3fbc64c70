# A private 5G standalone network with a co-located edge: a public study measured closed-loop
# medians of ~57 ms (docs/sources.md#delay). ~26 ms each way, tight jitter, almost no loss.
name: sa_edge
description: private 5G SA, co-located edge, ~26 ms each way, 3 ms jitter (~57 ms loop)
up: &dir
  delay: {model: shifted_gamma, mean: 0.026, jitter: 0.003, min: 0.020}
  loss: {model: bernoulli, p: 0.0005}
  reorder: false
down: *dir
