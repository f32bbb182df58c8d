chart: hier_fuzz
description: A small chart using every hierarchical key, mutated by tests/test_fuzz_loaders.py.
sample_time: 0.01
data:
  go: {scope: input, type: bool}
  level: {scope: input, type: double}
  hits: {scope: output, type: int}
  busy: {scope: output, type: bool}
  limit: {scope: parameter, type: int, initial: 3}
default:
  to: Run
  action: hits = 0
states:
  Run:
    history: deep
    default: Idle
    transitions:
      - to: /Halt
        condition: hits > limit and not in(Run.Idle)
    inner:
      - to: Work.Fast
        condition: level > 0.9
        action: busy = True
      - to_history: true
        condition: after(50, tick)
    states:
      Idle:
        entry: busy = False
        transitions:
          - to: Work
            condition: go
      Work:
        decomposition: parallel
        states:
          Fast:
            order: 2
            during: hits += 1
          Slow:
            order: 1
            default: Low
            states:
              Low:
                transitions: [{to: High, condition: "rand() < 0.1"}]
              High:
                during: busy = in(Fast) or level > 0.5
                transitions: [{to: Low, condition: "after(2, tick)"}]
  Halt:
    entry: busy = False
    transitions:
      - to: Run.Work
        condition: not go
