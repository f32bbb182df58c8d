# A small sampled loop for the diagram and scheduler tests:
# step -> sum -> PI -> packetize -> link -> unpack -> plant -> packetize -> unpack -> sum,
# and the cost J of the run.
# `net` switches the link between the paper's chain of charts and a plain wire.
# Chart paths are relative to this file.
diagram: small_loop
description: test loop (plant 5 e^(-0.5 s)/(1.5 s + 1), PI, packets every 0.1 s)
horizon: 5.0
parameters:
  kp: 0.2
  ki: 0.1
  net: false
blocks:
  ref:   {type: step, time: 0.0, initial: 0.0, final: 1.0}
  err:   {type: sum, signs: "+-"}
  pi:    {type: pi, kp: $kp, ki: $ki}
  act:   {type: packetize, period: 0.1}
  link:
    type: link
    network: $net
    charts:
      - ../../charts/packet_drop.yaml
      - ../../charts/random_delay.yaml
      - {chart: ../../charts/ooo_removal.yaml, sample_time: 0.1}
  urx:   {type: unpack, initial: 0.0}
  plant: {type: plant, num: [5.0], den: [1.5, 1.0], dead_time: 0.5}
  sens:  {type: packetize, period: 0.1}
  yrx:   {type: unpack, initial: 0.0}
  cost:  {type: cost, w1: 1.0, w2: 1.0}
wires:
  - ref.out -> err.in1
  - yrx.out -> err.in2
  - err.out -> pi.in
  - pi.out -> act.in
  - act.out -> link.in
  - link.out -> urx.in
  - urx.out -> plant.in
  - plant.out -> sens.in
  - sens.out -> yrx.in
  - ref.out -> cost.r
  - plant.dense -> cost.y
  - pi.dense -> cost.u
log:
  r: ref.out
  y: plant.out
  u: pi.out
  y_rx: yrx.out
  u_rx: urx.out
