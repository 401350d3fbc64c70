# No added delay, no loss: the relay alone (benchmarks, and tests of everything else).
name: ideal
description: no added delay or loss
up: &dir
  delay: {model: constant, value: 0.0}
  loss: {model: none}
down: *dir
