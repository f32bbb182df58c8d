# The paper's networked PI loop (charts/paper_loop.yaml) with a stop-and-wait ARQ link in place of
# packet drop on both links: each try is lost with probability p_drop, lost tries are retransmitted
# up to max_tries, and the link has outages. Run it with
# `ncs-fsm simulate charts/examples/arq_loop.yaml`.
diagram: arq_loop
description: >
  The paper loop with ARQ links: arq_link -> random delay -> out-of-order removal on both the
  sensor->controller and the controller->actuator link.
horizon: 30.0
parameters:
  kp: 0.1563          # the paper's GA-tuned gains
  ki: 0.0939
  p_drop: 0.1         # probability of packet drop-out, both links
  delay_max: 0.2      # upper bound of the random delay (s), above the 0.1 s sampling time
  delay_law: uniform  # uniform | exponential | constant
  delay_mean: 0.1     # mean of the exponential law before truncation (s)
  packet_period: 0.1  # packets every 0.1 s
  max_tries: 3        # ARQ: tries per packet
  timeout: 4          # ARQ: chart steps waited for an ack
  p_fail: 0.001       # ARQ: link failure and repair probabilities per chart step
  p_repair: 0.05
  ooo_period: 0.1     # out-of-order removal runs at the packet rate, as in the paper
blocks:
  ref:      {type: step, time: 0.0, initial: 0.0, final: 1.0}
  ctrl_err: {type: sum, signs: "+-"}          # controller input: r - received y
  pi:       {type: pi, kp: $kp, ki: $ki, form: continuous}
  actuator: {type: packetize, period: $packet_period}
  ca:
    type: link                                # controller -> actuator
    charts:
      - chart: arq_link.yaml
        set: {p_loss: $p_drop, max_tries: $max_tries, timeout: $timeout, p_fail: $p_fail, p_repair: $p_repair}
      - chart: ../random_delay.yaml
        set: {delay_max: $delay_max, law: $delay_law, delay_mean: $delay_mean}
      - chart: ../ooo_removal.yaml
        sample_time: $ooo_period
  u_rx:     {type: unpack, initial: 0.0}      # actuator value held (zero-order hold)
  plant:    {type: plant, num: [5.0], den: [1.5, 1.0], dead_time: 1.0}
  sensor:   {type: packetize, period: $packet_period}
  sc:
    type: link                                # sensor -> controller
    charts:
      - chart: arq_link.yaml
        set: {p_loss: $p_drop, max_tries: $max_tries, timeout: $timeout, p_fail: $p_fail, p_repair: $p_repair}
      - chart: ../random_delay.yaml
        set: {delay_max: $delay_max, law: $delay_law, delay_mean: $delay_mean}
      - chart: ../ooo_removal.yaml
        sample_time: $ooo_period
  y_rx:     {type: unpack, initial: 0.0}      # received plant output, held
  track:    {type: sum, signs: "+-"}          # e = r - y, the error the cost integrates
  cost:     {type: cost, w1: 1.0, w2: 1.0}
wires:
  - ref.out -> ctrl_err.in1
  - y_rx.out -> ctrl_err.in2
  - ctrl_err.out -> pi.in
  - pi.out -> actuator.in
  - actuator.out -> ca.in
  - ca.out -> u_rx.in
  - u_rx.out -> plant.in
  - plant.out -> sensor.in
  - sensor.out -> sc.in
  - sc.out -> y_rx.in
  - ref.out -> track.in1
  - plant.out -> track.in2
  - ref.out -> cost.r
  - plant.dense -> cost.y
  - pi.dense -> cost.u
log:
  r: ref.out
  y: plant.out
  u: pi.out
  e: track.out
  y_rx: y_rx.out
  u_rx: u_rx.out
# Real-time test-bed (ncs-fsm testbed): which blocks run in which node. Each link's charts run
# on the receiving side of the link, as in the paper; wires between nodes become UDP packets.
nodes:
  plant: [ref, plant, sensor, ca, u_rx, track, cost]
  controller: [ref, ctrl_err, pi, actuator, sc, y_rx]
