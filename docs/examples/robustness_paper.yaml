# The paper loop's robustness map at the paper's gains (the diagram's, Kp = 0.1563, Ki = 0.0939).
#   ncs-fsm sweep --study docs/examples/robustness_paper.yaml
# is the same sweep as
#   ncs-fsm sweep --grid p_drop=0:0.4:9 --grid delay_max=0,0.1,0.2,0.5 --runs 200
#     --engine compiled --out docs/examples/out/robustness_paper
study: E[J] at the paper's gains (Kp 0.1563, Ki 0.0939)
axes:
  p_drop: 0:0.4:9
  delay_max: [0, 0.1, 0.2, 0.5]
runs: 200
engine: compiled
out: out/robustness_paper
