chart: events_fuzz
description: A small chart using every event key of issue 13, mutated by tests/test_fuzz_loaders.py.
sample_time: 0.01
events:
  go: {scope: input, description: starts the work}
  stop: {}
  ping: {scope: local, description: sent to the link}
  ack: {scope: local}
data:
  level: {scope: input, type: double}
  hits: {scope: output, type: int}
  busy: {scope: output, type: bool}
  limit: {scope: parameter, type: int, initial: 3}
decomposition: parallel
states:
  Sender:
    order: 1
    default: {to: Idle, action: hits = 0}
    states:
      Idle:
        entry: busy = False
        transitions:
          - to: Wait
            event: go
            action: send(ping, Link)
      Wait:
        on:
          - when: ack
            do: hits += 1
          - when: every(2, ack)
            do: busy = True
        transitions:
          - to: Idle
            event: after(3, ack)
            condition: hits > limit or level > 0.5
          - to: Idle
            condition: temporalCount(stop) >= 2 and not in(Link.Down)
  Link:
    order: 2
    default: Up
    states:
      Up:
        transitions:
          - to: Down
            event: ping
            condition: rand() < 0.1
            condition_action: |
              if level > 0.9:
                  send(ack)
          - to: Up
            event: ping
            action: send(ack, Sender)
      Down:
        transitions: [{to: Up, event: stop}]
