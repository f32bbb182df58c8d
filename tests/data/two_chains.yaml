# Two independent chains (no wire between them) for the equal-time order test: the scheduler
# sorts by direct feedthrough and breaks ties by the order blocks are listed here.
diagram: two_chains
horizon: 1.0
blocks:
  b_ref:  {type: step, time: 0.3, final: 2.0}
  a_sum:  {type: sum, signs: "++"}
  a_ref:  {type: step, time: 0.2}
  b_pack: {type: packetize, period: 0.1}
  b_rx:   {type: unpack}
  a_pack: {type: packetize, period: 0.05}
  a_rx:   {type: unpack}
wires:
  - a_ref.out -> a_sum.in1
  - a_ref.out -> a_sum.in2
  - a_sum.out -> a_pack.in
  - a_pack.out -> a_rx.in
  - b_ref.out -> b_pack.in
  - b_pack.out -> b_rx.in
log:
  a: a_rx.out
  b: b_rx.out
