# yaml-language-server: $schema=../../ncs_fsm/chart/schema.json
chart: outage_link
description: >
  A link with two parallel regions. Outage is a two-state (Gilbert-like) outage process: the
  link goes Down with probability p_fail per tick and comes back Up with probability p_repair,
  so over a long run it is down a fraction p_fail / (p_fail + p_repair) of the time. Loss runs
  second, so it sees this tick's outage state through in(Outage.Down): each new packet (a new
  sequence number at the held input) is lost when the link is down, dropped with probability
  p_drop otherwise (Bernoulli loss), and else passed on at once.
sample_time: 0.01
decomposition: parallel
data:
  inp:         {scope: input, type: packet, description: the packet offered (held; a new seq is a new packet)}
  out:         {scope: output, type: packet, description: "the packet passed on, only at the tick it arrives"}
  p_fail:      {scope: parameter, type: double, initial: 0.001, min: 0, max: 1, description: probability per tick that the link goes down}
  p_repair:    {scope: parameter, type: double, initial: 0.05, min: 0, max: 1, description: probability per tick that it comes back}
  p_drop:      {scope: parameter, type: double, initial: 0.1, min: 0, max: 1, description: probability that a packet is dropped while up}
  last_seq:    {scope: local, type: int, initial: -1}
  sent:        {scope: output, type: int, initial: 0, description: packets offered}
  passed:      {scope: output, type: int, initial: 0}
  dropped:     {scope: output, type: int, initial: 0, description: packets dropped while up}
  lost_outage: {scope: output, type: int, initial: 0, description: packets lost because the link was down}
  outages:     {scope: output, type: int, initial: 0}
  down:        {scope: output, type: bool, initial: false, description: "in(Outage.Down), as Loss saw it"}
states:
  Outage:                       # runs first (file order)
    default: Up
    states:
      Up:
        transitions:
          - to: Down
            condition: rand() < p_fail
      Down:
        entry: outages += 1
        transitions:
          - to: Up
            condition: rand() < p_repair
  Loss:                         # runs second, so it sees this tick's outage state
    default: Pass
    states:
      Pass:
        during: |
          out.valid = False
          down = in(Outage.Down)
          if inp.valid and inp.seq > last_seq:
              last_seq = inp.seq
              sent += 1
              if in(Outage.Down):
                  lost_outage += 1
              elif rand() < p_drop:
                  dropped += 1
              else:
                  out = inp
                  passed += 1
