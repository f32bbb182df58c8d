# The paper loop's robustness map at the gains tuned once for its nominal network
# (docs/paper-reproduction.md, "Tuning": ncs-fsm tune --seed 1, GA, Kp = 0.1423, Ki = 0.0782).
#   ncs-fsm sweep --study docs/examples/robustness_tuned.yaml
# is the same sweep as
#   ncs-fsm sweep --grid p_drop=0:0.4:9 --grid delay_max=0,0.1,0.2,0.5 --kp 0.1423 --ki 0.0782
#     --runs 200 --engine compiled --out docs/examples/out/robustness_tuned
study: E[J] at the tuned gains (Kp 0.1423, Ki 0.0782)
description: the paper loop over drop probability x delay bound, gains tuned at the nominal network
axes:
  p_drop: 0:0.4:9                # 9 values, 0 to 0.4
  delay_max: [0, 0.1, 0.2, 0.5]  # seconds
gains: {kp: 0.1423, ki: 0.0782}
runs: 200
seed: 0
engine: compiled
out: out/robustness_tuned        # relative to this file
stem: sweep
