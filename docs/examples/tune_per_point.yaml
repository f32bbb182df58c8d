# Gains tuned at every point: a small GA (pop 12, 6 generations, M = 8 search seeds, seed 1),
# the same search seeds and GA seed at every point, then E[J] on 100 runs at the gains found.
#   ncs-fsm sweep --study docs/examples/tune_per_point.yaml
study: gains tuned per delay bound
axes:
  delay_max: [0, 0.2, 0.5, 1.0]
set:
  p_drop: 0.1
runs: 100
engine: compiled
tune:
  optimizer: ga
  pop: 12
  generations: 6
  runs: 8
  seed: 1
  bounds: [0, 0.5, 0, 0.3]
out: out/tune_per_point
