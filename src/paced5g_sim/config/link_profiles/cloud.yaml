# A distant cloud instead of the edge: 106-140 ms closed loop in a public study (docs/sources.md#delay).
# ~63 ms each way, 8 ms jitter, 0.2 % loss: a closed loop of ~130 ms.
name: cloud
description: cloud data centre, ~63 ms each way, 8 ms jitter (~130 ms loop)
up: &dir
  delay: {model: shifted_gamma, mean: 0.063, jitter: 0.008, min: 0.048}
  loss: {model: bernoulli, p: 0.002}
  reorder: false
down: *dir
