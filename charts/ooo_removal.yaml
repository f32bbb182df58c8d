# yaml-language-server: $schema=../ncs_fsm/chart/schema.json
chart: ooo_removal
description: >
  Out-of-order packet removal (paper Fig. 5). Runs at the packet rate. Stores the time-stamped
  packets received (the last buffer_size of them) and at every step outputs the buffered packet
  with the highest time stamp if it is newer than the last one passed; otherwise it holds the last
  output. Packets not passed are discarded and counted. The search looks at this step's arrivals
  only, which gives the same packet as searching the whole buffer: every packet stored at an
  earlier step had a stamp at most last_stamp when that step ended (it was passed, or it lost to
  the packet passed, or to last_stamp), and last_stamp never decreases, so the buffer's newest
  packet is newer than last_stamp exactly when the newest arrival is, and is then that arrival
  (with buffer_size >= in_width every arrival is still in the buffer; a smaller buffer still
  judges every arrival). Ties between equal stamps go to the first in the frame.
sample_time: 0.1
data:
  inp:          {scope: input, type: packet, size: in_width, description: packets arrived since the last step}
  out:          {scope: output, type: packet, description: the newest packet passed (held)}
  fresh:        {scope: output, type: bool, initial: false, description: out changed at this step}
  in_width:     {scope: parameter, type: int, initial: 8, description: frame slots per step}
  buffer_size:  {scope: parameter, type: int, initial: 1000}
  buf:          {scope: local, type: packet, size: buffer_size}
  head:         {scope: local, type: int, initial: 0}
  last_stamp:   {scope: local, type: double, initial: -inf}
  arrived:      {scope: local, type: int, initial: 0}
  received:     {scope: output, type: int, initial: 0}
  passed:       {scope: output, type: int, initial: 0}
  discarded:    {scope: output, type: int, initial: 0}
  stored:       {scope: output, type: int, initial: 0, description: packets in the buffer}
functions:
  init:
    body: |
      buf.valid = False
      head = 0
      last_stamp = -inf
  in_q:
    description: store the packets that arrived, overwriting the oldest when the buffer is full
    body: |
      arrived = 0
      if any(inp.valid):
          for j in range(in_width):
              if inp[j].valid:
                  buf[head] = inp[j]
                  head = (head + 1) % buffer_size
                  arrived += 1
      received += arrived
      stored = min(received, buffer_size)
  sel_q:
    outputs: {n: int}
    description: >
      frame slot of the newest packet that arrived at this step, or -1 when none arrived or it is
      not newer than the last one passed (see the chart's description for why the rest of the
      buffer need not be searched)
    body: |
      n = -1
      if arrived > 0:
          n = argmax(where(inp.valid, inp.stamp, -inf))
          if inp[n].stamp <= last_stamp:
              n = -1
  out_q:
    inputs: {n: int}
    body: |
      fresh = False
      if n >= 0:
          out = inp[n]
          last_stamp = inp[n].stamp
          fresh = True
          passed += 1
          discarded += arrived - 1
      else:
          discarded += arrived
  step:
    body: |
      in_q()
      out_q(sel_q())
default:
  to: Remove_out_of_order
  action: init()
states:
  Remove_out_of_order:
    entry: |
      step()
    during: |
      step()
