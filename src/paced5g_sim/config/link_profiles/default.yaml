# Calibrated to the paper's Fig. 3: the closed-loop delay the edge measures by command loop-back
# (down + up + the MPC's solve and the ROS/tunnel hops, a few ms) averages ~67 ms with visible
# jitter. Each direction: 30 ms mean, right-skewed (shifted gamma, 5 ms std, never below 22 ms)
# and first in, first out like 5G's in-order delivery, so a late datagram holds back the ones
# behind it (HARQ-like); that holding adds ~1 ms a direction under mission traffic. The link's
# share of the loop is then ~62 ms (test_sim_link.py checks it), ~67 ms with the edge's compute.
name: default
description: 5G to an edge data centre, ~31 ms each way, 5 ms jitter, 0.1 % loss (paper Fig. 3, ~67 ms loop)
up: &dir
  delay: {model: shifted_gamma, mean: 0.030, jitter: 0.005, min: 0.022}
  loss: {model: bernoulli, p: 0.001}
  duplicate: 0.0
  reorder: false
down: *dir
