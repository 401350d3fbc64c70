# For robustness tests of the tunnel and the estimator: jitter large enough to reorder,
# duplicates, bursty loss and a 2 s outage 15 s after the emulator starts.
name: stress
description: 31 ms, 15 ms jitter with reordering, 1 % duplicates, 3 % bursty loss, 2 s outage at t = 15 s
up: &dir
  delay: {model: normal, mean: 0.031, jitter: 0.015, min: 0.005}
  loss: {model: gilbert_elliott, rate: 0.03, mean_burst: 4}
  duplicate: 0.01
  reorder: true
  outages: [{start: 15.0, duration: 2.0}]
down: *dir
