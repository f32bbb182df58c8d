# yaml-language-server: $schema=../../ncs_fsm/chart/schema.json
chart: arq_link
description: >
  A stop-and-wait ARQ link (a hierarchical chart). The sender holds the newest packet offered at
  its input; superstate Connected sends it (Sending), waits for the ack (WaitAck) and retransmits
  on timeout, at most max_tries tries per packet, then gives the packet up. Each try is lost with
  probability p_loss; a try that gets through is delivered at once (the receiver passes each
  sequence number once) and its ack comes back after rtt ticks unless it is lost (p_ack_loss).
  The link fails with probability p_fail per tick: one supertransition leaves Connected from
  whichever phase is active, the ack in flight is lost, and when the link is repaired (p_repair
  per tick) Connected's shallow history resumes the interrupted phase. A try is made by the
  transition into Sending (it sets pending_try, and Sending's entry makes the try), so when the
  outage interrupted Sending, history re-enters Sending without a new try: the frame went out
  before the outage, and its ack is lost, so WaitAck times out and retransmits within max_tries.
  Packets offered while the sender is busy or the link is down are superseded by newer ones
  (counted in skipped).
sample_time: 0.01
data:
  inp:        {scope: input, type: packet, description: the packet offered (held; a new seq is a new packet)}
  out:        {scope: output, type: packet, description: "the packet delivered, only at the tick it arrives"}
  p_loss:     {scope: parameter, type: double, initial: 0.1, min: 0, max: 1, description: probability that a try is lost}
  p_ack_loss: {scope: parameter, type: double, initial: 0.05, min: 0, max: 1, description: probability that an ack is lost}
  rtt:        {scope: parameter, type: int, initial: 2, min: 1, description: ticks from a try to its ack}
  timeout:    {scope: parameter, type: int, initial: 4, min: 1, description: ticks waited for the ack before retrying}
  max_tries:  {scope: parameter, type: int, initial: 3, min: 1, description: tries per packet}
  p_fail:     {scope: parameter, type: double, initial: 0.001, min: 0, max: 1, description: probability per tick that the link goes down}
  p_repair:   {scope: parameter, type: double, initial: 0.05, min: 0, max: 1, description: probability per tick that it comes back}
  frame:      {scope: local, type: packet, description: the packet being sent}
  last_seq:   {scope: local, type: int, initial: -1, description: newest sequence number taken}
  rx_seq:     {scope: local, type: int, initial: -1, description: newest sequence number delivered}
  acked:      {scope: local, type: bool, initial: false, description: the ack of the last try is on its way}
  pending_try: {scope: local, type: bool, initial: false, description: "Sending's next entry makes a try (not a history re-entry)"}
  tries:      {scope: output, type: int, initial: 0, description: tries of the current packet}
  sent:       {scope: output, type: int, initial: 0, description: tries made (first tries and retransmissions)}
  retransmissions: {scope: output, type: int, initial: 0}
  delivered:  {scope: output, type: int, initial: 0, description: packets delivered (each once)}
  duplicates: {scope: output, type: int, initial: 0, description: tries that got through again after a lost ack}
  gave_up:    {scope: output, type: int, initial: 0, description: packets given up after max_tries}
  skipped:    {scope: output, type: int, initial: 0, description: packets superseded before they were taken}
  outages:    {scope: output, type: int, initial: 0}
  down:       {scope: output, type: bool, initial: false}
default: Connected
states:
  Connected:
    history: shallow            # back in where the outage interrupted it
    default: Idle
    during: out.valid = False   # out carries a packet only at the tick it is delivered
    exit: out.valid = False
    transitions:
      - to: LinkDown            # one supertransition out, whichever phase is active
        condition: rand() < p_fail
    states:
      Idle:
        transitions:
          - to: Sending
            condition: inp.valid and inp.seq > last_seq
            action: |
              skipped += inp.seq - last_seq - 1
              frame = inp
              last_seq = inp.seq
              tries = 0
              pending_try = True
      Sending:
        entry: |
          if pending_try:
              pending_try = False
              tries += 1
              sent += 1
              if tries > 1:
                  retransmissions += 1
              acked = False
              if rand() >= p_loss:
                  if frame.seq > rx_seq:
                      out = frame
                      rx_seq = frame.seq
                      delivered += 1
                  else:
                      duplicates += 1
                  acked = rand() >= p_ack_loss
        transitions:
          - to: WaitAck
      WaitAck:
        transitions:
          - to: Idle
            condition: acked and after(rtt, tick)
          - to: Sending         # retransmission
            condition: after(timeout, tick) and tries < max_tries
            action: pending_try = True
          - to: Idle
            condition: after(timeout, tick)
            action: gave_up += 1
  LinkDown:
    entry: |
      outages += 1
      acked = False
      down = True
    exit: down = False
    transitions:
      - to: Connected           # entered through its history
        condition: rand() < p_repair
