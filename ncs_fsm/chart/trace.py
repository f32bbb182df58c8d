"""Trace replay (issue 15): a measured link carried into simulation as an ordinary chart.

``ncs-fsm testbed linktest --trace link.csv`` writes one row per packet sent, ``seq,lost,delay_s``
(``delay_s``: the one-way latency of its first arrival, in seconds, empty when it was lost);
:func:`read_trace_csv` reads such a file back, every problem located (``link.csv:7: ...``), at
most :data:`MAX_TRACE_PACKETS` rows (the limit ``max_trace_packets``). :func:`trace_chart_text`
turns the rows into a chart: the i-th packet offered (a new sequence number at its input) takes
row ``i mod n``; it is lost when the row says so, else it leaves after the row's delay quantised
down to whole chart steps, as ``random_delay.yaml`` quantises. The chart is data like any other
(the table is written into its functions, ``ENTRIES_PER_FUNCTION`` statements each, so every
action text stays far below ``max_action_length``), so it can be read, edited and put into a
link: ``ncs-fsm chart from-trace link.csv links_measured.yaml`` then
``ncs-fsm simulate --link sc=links_measured.yaml,ooo_removal.yaml``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..engine.runner import InputError
from ..errors import limit_exceeded

MAX_TRACE_PACKETS = 10_000  # rows of a trace (max_trace_packets): the chart holds them all
MAX_TRACE_BYTES = 4 * 1024 * 1024  # bytes of a trace file (max_trace_bytes), read unblocking
ENTRIES_PER_FUNCTION = 200  # table statements per function of the generated chart
HEADER = ("seq", "lost", "delay_s")


@dataclass(frozen=True)
class TracePacket:
    seq: int
    lost: bool
    delay_s: float  # nan when lost


def trace_from_arrivals(seqs: Sequence[int], latencies_ns: Sequence[int],
                        sent: int) -> tuple[TracePacket, ...]:
    """One row per packet sent (seq 0 .. sent-1): its first arrival's latency, or lost.
    Duplicates and packets numbered outside the range sent are left out."""
    first: dict[int, int] = {}
    for s, lat in zip(seqs, latencies_ns, strict=True):
        if 0 <= s < sent and s not in first:
            first[s] = lat
    return tuple(TracePacket(i, i not in first, first[i] / 1e9 if i in first else math.nan)
                 for i in range(sent))


def write_trace_csv(path: str, packets: Iterable[TracePacket]) -> None:
    from ..userfile import open_text_for_writing

    with open_text_for_writing(path) as f:  # a FIFO nobody reads: an error, not a hang
        w = csv.writer(f)
        w.writerow(HEADER)
        for p in packets:
            w.writerow([p.seq, int(p.lost), "" if p.lost else repr(float(p.delay_s))])


def _row(path: str, line: int, row: list[str]) -> TracePacket:
    where = f"{path}:{line}"
    if len(row) != 3:
        raise InputError(f"{where}: expected 3 values (seq,lost,delay_s), got {len(row)}")
    seq, lost, delay = (c.strip() for c in row)
    try:
        n = int(seq)
    except ValueError:
        raise InputError(f"{where}: seq: expected an integer, got {seq!r}") from None
    if lost.lower() not in ("0", "1", "true", "false"):
        raise InputError(f"{where}: lost: expected 0, 1, true or false, got {lost!r}")
    is_lost = lost.lower() in ("1", "true")
    if is_lost:
        if delay:
            raise InputError(f"{where}: delay_s: a lost packet has no delay (leave it empty), "
                             f"got {delay!r}")
        return TracePacket(n, True, math.nan)
    try:
        d = float(delay)
    except ValueError:
        raise InputError(f"{where}: delay_s: expected a number of seconds, got {delay!r}") \
            from None
    if not (math.isfinite(d) and 0.0 <= d <= 1000.0):
        raise InputError(f"{where}: delay_s: expected a finite number of seconds from 0 to "
                         f"1000, got {delay!r}")
    return TracePacket(n, False, d)


def read_trace_csv(path: str) -> tuple[TracePacket, ...]:
    """The rows of a trace file, in file order; InputError naming the file and line."""
    from ..userfile import read_text

    text = read_text(path, MAX_TRACE_BYTES, "max_trace_bytes", "the trace file is larger")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        rows = list(reader)
    except csv.Error as exc:  # an unterminated quote, a cell over the csv module's limit
        raise InputError(f"{path}:{max(1, reader.line_num)}: not a CSV row: {exc}") from None
    if not rows or tuple(c.strip() for c in rows[0]) != HEADER:
        raise InputError(f"{path}:1: expected the header {','.join(HEADER)} (as written by "
                         "ncs-fsm testbed linktest --trace)")
    body = [(i + 2, r) for i, r in enumerate(rows[1:]) if r]
    if not body:
        raise InputError(f"{path}: the trace has no packets")
    if len(body) > MAX_TRACE_PACKETS:
        raise InputError(f"{path}: " + limit_exceeded(
            "max_trace_packets", MAX_TRACE_PACKETS, f"the trace has {len(body)} packets"))
    return tuple(_row(path, line, r) for line, r in body)


def _table_functions(packets: Sequence[TracePacket]) -> list[str]:
    lines: list[str] = []
    for k in range(0, len(packets), ENTRIES_PER_FUNCTION):
        part = packets[k:k + ENTRIES_PER_FUNCTION]
        body = [f"          tr_lost[{k + i}] = True" if p.lost else
                f"          tr_delay[{k + i}] = {float(p.delay_s)!r}"
                for i, p in enumerate(part)]
        lines += [f"  table_{k // ENTRIES_PER_FUNCTION}:",
                  f"    description: rows {k} to {k + len(part) - 1} of the trace",
                  "    body: |", *(b[4:] for b in body)]
    return lines


def _yaml_float(x: float) -> str:
    """``x`` as YAML reads back as a float: ``1e-05`` is a string to YAML 1.1 (it wants a dot)."""
    text = repr(float(x))
    return text.replace("e", ".0e", 1) if "e" in text and "." not in text else text


def trace_chart_text(packets: Sequence[TracePacket], name: str = "trace_replay",
                     sample_time: float = 0.01, source: str = "") -> str:
    """The YAML text of a chart replaying ``packets`` (see the module)."""
    if not packets:
        raise InputError("the trace has no packets")
    if len(packets) > MAX_TRACE_PACKETS:
        raise InputError(limit_exceeded("max_trace_packets", MAX_TRACE_PACKETS,
                                        f"the trace has {len(packets)} packets"))
    n = len(packets)
    lost = sum(p.lost for p in packets)
    calls = "\n".join(f"      table_{k}()" for k in range(-(-n // ENTRIES_PER_FUNCTION)))
    src = f", from {source}" if source else ""
    head = f"""# Generated by ncs-fsm chart from-trace{src}: a measured link, replayed.
chart: {json.dumps(name)}
description: >
  Trace replay of a measured link ({n} packets, {lost} lost{src}). The i-th packet offered (a new
  sequence number at the input, held or not) takes row i mod {n} of the trace: it is lost when the
  row says so, else it leaves after the row's delay, quantised down to whole chart steps
  (floor(d / sample_time + 1e-9)), in a frame of the packets leaving at this tick. Put it first
  in a link, before out-of-order removal.
sample_time: {_yaml_float(sample_time)}
data:
  inp:        {{scope: input, type: packet, description: a new seq is a new packet}}
  out:        {{scope: output, type: packet, size: out_width}}
  queue_size: {{scope: parameter, type: int, initial: 64, min: 1, description: packets in flight}}
  out_width:  {{scope: parameter, type: int, initial: 8, min: 1}}
  tr_lost:    {{scope: local, type: bool, size: {n}, description: the trace's lost flags}}
  tr_delay:   {{scope: local, type: double, size: {n}, description: "the trace's delays (s)"}}
  row:        {{scope: local, type: int, initial: 0, description: the next row of the trace}}
  last_seq:   {{scope: local, type: int, initial: -1}}
  q:          {{scope: local, type: packet, size: queue_size}}
  q_due:      {{scope: local, type: int, size: queue_size}}
  now:        {{scope: local, type: int, initial: 0}}
  n_queued:   {{scope: local, type: int, initial: 0}}
  delay:      {{scope: output, type: double, initial: 0.0, description: "last delay (s)"}}
  n_in:       {{scope: output, type: int, initial: 0}}
  n_out:      {{scope: output, type: int, initial: 0}}
  dropped:    {{scope: output, type: int, initial: 0, description: packets lost as the trace says}}
  overflow:   {{scope: output, type: int, initial: 0, description: lost to a full queue or frame}}
functions:
"""
    tail = f"""  init:
    body: |
      q.valid = False
      q_due = 0
{calls}
  in_q:
    body: |
      if inp.valid and inp.seq != last_seq:
          last_seq = inp.seq
          n_in += 1
          j = row
          row = (row + 1) % {n}
          if tr_lost[j]:
              dropped += 1
          else:
              i = first(~q.valid)
              if i < 0:
                  overflow += 1
              else:
                  steps = floor(tr_delay[j] / sample_time + 1e-9)
                  q[i] = inp
                  q_due[i] = now + steps
                  delay = steps * sample_time
                  n_queued += 1
  pop:
    body: |
      out.valid = False
      in_q()
      if n_queued > 0:
          for j in range(queue_size):
              n = first(q.valid & (q_due <= now))
              if n < 0:
                  return
              if j < out_width:
                  out[j] = q[n]
                  n_out += 1
              else:
                  overflow += 1
              q[n].valid = False
              n_queued -= 1
default:
  to: Replay
  action: init()
states:
  Replay:
    entry: pop()
    during: |
      now += 1
      pop()
"""
    return head + "\n".join(_table_functions(packets)) + "\n" + tail


__all__ = ["MAX_TRACE_PACKETS", "TracePacket", "read_trace_csv", "trace_chart_text",
           "trace_from_arrivals", "write_trace_csv"]
