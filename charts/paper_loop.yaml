# The paper's networked control loop (Mukherjee et al., Fig. 1 and 2): FOPTD plant
# 5 e^(-s)/(1.5 s + 1) controlled by a PI over two unreliable links, each the chain
# packet drop -> random delay -> out-of-order removal. Run it with `ncs-fsm simulate`.
diagram: paper_loop
description: >
  Unit step reference; sensor packets every 0.1 s over the sensor->controller link; the
  controller's output is packetised every 0.1 s and sent over the controller->actuator link;
  both links drop packets with probability p_drop and delay them up to delay_max.
horizon: 30.0
parameters:
  kp: 0.1563          # the paper's GA-tuned gains
  ki: 0.0939
  p_drop: 0.1         # probability of packet drop-out, both links
  delay_max: 0.2      # upper bound of the random delay (s), above the 0.1 s sampling time
  delay_law: uniform  # uniform | exponential | constant
  delay_mean: 0.1     # mean of the exponential law before truncation (s)
  packet_period: 0.1  # packets every 0.1 s
  ratio: 10           # network chart steps per packet (0.1 s / 0.01 s)
  ooo_period: 0.1     # out-of-order removal runs at the packet rate, as in the paper
blocks:
  ref:      {type: step, time: 0.0, initial: 0.0, final: 1.0}
  ctrl_err: {type: sum, signs: "+-"}          # controller input: r - received y
  pi:       {type: pi, kp: $kp, ki: $ki, form: continuous}
  actuator: {type: packetize, period: $packet_period}
  ca:
    type: link                                # controller -> actuator
    charts:
      - chart: packet_drop.yaml
        set: {p: $p_drop, ratio: $ratio}
      - chart: random_delay.yaml
        set: {delay_max: $delay_max, law: $delay_law, delay_mean: $delay_mean}
      - chart: ooo_removal.yaml
        sample_time: $ooo_period
  u_rx:     {type: unpack, initial: 0.0}      # actuator value held (zero-order hold)
  plant:    {type: plant, num: [5.0], den: [1.5, 1.0], dead_time: 1.0}
  sensor:   {type: packetize, period: $packet_period}
  sc:
    type: link                                # sensor -> controller
    charts:
      - chart: packet_drop.yaml
        set: {p: $p_drop, ratio: $ratio}
      - chart: random_delay.yaml
        set: {delay_max: $delay_max, law: $delay_law, delay_mean: $delay_mean}
      - chart: ooo_removal.yaml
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
