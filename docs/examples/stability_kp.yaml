# Where the paper loop goes unstable: E[J] over the proportional gain x the delay bound, the
# integral gain fixed at the tuned 0.0782 and the paper's network otherwise (p_drop 0.1).
#   ncs-fsm sweep --study docs/examples/stability_kp.yaml
study: E[J] over Kp x delay_max (Ki 0.0782, p_drop 0.1)
axes:
  kp: 0.1:0.8:8
  delay_max: [0, 0.1, 0.2, 0.5]
set:
  ki: 0.0782
runs: 200
engine: compiled
out: out/stability_kp
