"""The loader on messages (issue #13, docs/design/events-junctions-messages.md sections 5.5, 6.2,
6.4 and 8): the ``message:`` key of a datum, message operations in actions and message triggers,
with one test per loader error of the design's table 6.4 (message rows) and of the checks this
implementation adds, each asserting the exact located line (with did-you-mean where a name or key
is misspelt). Stateflow's rules: "Set Properties for a Message" (scopes, queues), "Control Message
Activity in Stateflow Charts" (send, receive, discard, forward, isvalid, length); the URLs are in
the design's section 2."""

from __future__ import annotations

import pytest
from conftest import load_errors, load_text

from ncs_fsm.chart.lang import ir
from ncs_fsm.chart.model import MessageSpec

BASE = """\
chart: msgs
sample_time: 1
data:
  inp: {scope: input, type: packet, message: {queue: fifo, capacity: 4}}
  M:   {scope: input, type: int, message: {capacity: 2}}
  Q:   {scope: local, type: int, message: {queue: priority, capacity: n, priority: {type: int}}}
  L:   {scope: local, type: packet, message: {queue: lifo}}
  out: {scope: output, type: packet, message: {capacity: 2}}
  n:   {scope: parameter, type: int, initial: 4}
  x:   {scope: local, type: int}
default: A
states:
  A:
    during: |
      x = 1
    transitions:
      - {to: B, event: M, condition: M.data > 0}
  B: {}
"""
M_LINE = "M:   {scope: input, type: int, message: {capacity: 2}}"
OUT_LINE = "out: {scope: output, type: packet, message: {capacity: 2}}"


def during(code: str) -> str:
    return BASE.replace("      x = 1\n", f"      {code}\n")


def test_a_valid_chart_with_messages() -> None:
    m = load_text(BASE)
    specs = {d.name: d.message for d in m.data if d.message is not None}
    assert specs == {
        "inp": MessageSpec("fifo", 4), "M": MessageSpec("fifo", 2),
        "Q": MessageSpec("priority", "n", "int", "ascending"), "L": MessageSpec("lifo", 16),
        "out": MessageSpec("fifo", 2)}
    assert m.datum("out").size == 2 and m.datum("L").size is None  # an output is a frame
    assert m.datum("n").sizes == ("Q",)  # max_array_size applies to a capacity parameter
    keys = {k for k, _kind, _arr in m.temp_kinds}
    assert {"M::data", "M::valid", "M::dropped", "M::n", "Q::prio", "L::data.stamp"} <= keys
    tr = m.state("A").transitions[0]
    assert tr.event is None and tr.message == "M" and tr.label == "A -> B M [M.data > 0]"
    assert isinstance(tr.condition, ir.BoolOp)
    assert tr.condition.items[0] == ir.Receive("M", ir.BOOL)


@pytest.mark.parametrize(("text", "want"), [
    # design 6.4: message key on a non-scalar
    (BASE.replace(M_LINE, "M:   {scope: input, type: int, size: 3, message: {capacity: 2}}"),
     "x.yaml:5: data.M.message: a message carries one value: remove 'size' (a queue holds "
     "several: set 'capacity')"),
    # design 6.4: queue on an output message
    (BASE.replace(OUT_LINE, "out: {scope: output, type: packet, message: {queue: fifo}}"),
     "x.yaml:8: data.out.message.queue: an output message has no receiving queue (the receiver "
     "declares it)"),
    # design 6.4: priority queue without priority
    (BASE.replace(", priority: {type: int}}}", "}}"),
     "x.yaml:6: data.Q.message: queue: priority needs 'priority: {type: int, order: "
     "ascending}'"),
    # design 6.4: send of an input message / receive of an output one
    (during("send(inp)"),
     "x.yaml:15: states.A.during: 'inp' is an input message: it can be received, discarded, "
     "forwarded, not sent"),
    (during("x = int(receive(out))"),
     "x.yaml:15: states.A.during: 'out' is an output message: it is sent, not received"),
    # design 6.4: forward between types
    (during("forward(inp, Q)"),
     "x.yaml:15: states.A.during: forward(inp, Q): 'inp' carries packet, 'Q' carries int"),
    # keys and names, with did-you-mean
    (BASE.replace("message: {queue: lifo}", "message: {queue: lifo, capacty: 3}"),
     "x.yaml:7: data.L.message.capacty: unknown key 'capacty'; did you mean 'capacity'? "
     "(allowed: queue, capacity, priority)"),
    (BASE.replace("message: {queue: lifo}", "message: {queue: lfo}"),
     "x.yaml:7: data.L.message.queue: 'lfo' is not allowed; did you mean 'lifo'? (allowed: "
     "fifo, lifo, priority)"),
    (BASE.replace("capacity: n,", "capacity: nn,"),
     "x.yaml:6: data.Q.message.capacity: capacity 'nn' must be an int or the name of an int "
     "parameter; did you mean 'n'? (allowed: n)"),
    (during("discard(Mm)"), "x.yaml:15: states.A.during: unknown message 'Mm'; did you mean 'M'?"),
    (during("x = M.dat"), "x.yaml:15: states.A.during: message 'M' has no 'dat'; did you mean "
                          "'data'?"),
    # declarations this implementation refuses
    (BASE.replace(M_LINE, "M:   {scope: input, type: int, message: {capacity: 0}}"),
     "x.yaml:5: data.M.message.capacity: capacity must be at least 1"),
    (BASE.replace("out: {scope: output, type: packet", "out: {scope: output, type: int"),
     "x.yaml:8: data.out.message: an output message leaves the chart as a packet frame: "
     "declare it 'type: packet' (this version has no frames of int values)"),
    (BASE.replace(M_LINE, "M:   {scope: input, type: int, message: {queue: priority, "
                          "capacity: 2, priority: {type: int}}}"),
     "x.yaml:5: data.M.message.queue: an input message arrives without a priority (a wire "
     "carries its data only): use queue fifo or lifo, and forward it to a local priority queue"),
    (BASE.replace("message: {queue: lifo}", "message: {queue: lifo, priority: {type: int}}"),
     "x.yaml:7: data.L.message.priority: 'priority' is only for queue: priority"),
    (BASE.replace(M_LINE, "M:   {scope: input, type: int, initial: 3, message: {capacity: 2}}"),
     "x.yaml:5: data.M.message: a message has no initial value: its data is 0 until written "
     "(remove 'initial')"),
    (BASE.replace("  x:   {scope: local, type: int}\n", "  x:   {scope: local, type: int}\n"
                  "  pp:  {scope: parameter, type: int, message: {capacity: 2}}\n"),
     "x.yaml:11: data.pp.message: a parameter cannot be a message (scope input, local or "
     "output)"),
    (BASE.replace("  x:   {scope: local, type: int}\n", "  x:   {scope: local, type: int}\n"
                  "  E:   {scope: local, type: enum, values: [a, b], message: {}}\n"),
     "x.yaml:11: data.E.message: a message carries double, int, bool or packet data, not an "
     "enum (send the member's index as an int)"),
    # uses this implementation refuses (design 6.2)
    (during("discard(x)"), "x.yaml:15: states.A.during: 'x' is not a message; declare it under "
                           "'data:' with a 'message:' key"),
    (during("x = M"), "x.yaml:15: states.A.during: 'M' is a message, not a value: read its data "
                      "as M.data, test it with receive(M) or isvalid(M)"),
    # assigning to the message itself would write nothing (review of #13): refused like a read
    (during("Q = 3"), "x.yaml:15: states.A.during: 'Q' is a message, not a value: write its "
                      "data as Q.data = ... and send it with send(Q)"),
    (during("Q += 1"), "x.yaml:15: states.A.during: 'Q' is a message, not a value: write its "
                       "data as Q.data = ... and send it with send(Q)"),
    (during("L = inp.data"), "x.yaml:15: states.A.during: 'L' is a message, not a value: write "
                             "its data as L.data = ... and send it with send(L)"),
    (during("out[0] = 1"), "x.yaml:15: states.A.during: 'out' is a message, not a value: write "
                           "its data as out.data = ... and send it with send(out)"),
    (during("M = 3"), "x.yaml:15: states.A.during: 'M' is an input message, not a value: it is "
                      "received, not assigned; read its data as M.data after receive(M)"),
    (during("x = M.priority"), "x.yaml:15: states.A.during: 'M' has no priority: only a message "
                               "with queue: priority has one"),
    (during("M.data = 3"), "x.yaml:15: states.A.during: 'M' is an input message: its data is "
                           "read-only"),
    (during("x = out.data.seq"), "x.yaml:15: states.A.during: 'out' is an output message: its "
                                 "data is written and sent, not read"),
    (during("x = discard(M)"), "x.yaml:15: states.A.during: discard() is a statement and has no "
                               "value: write it on a line of its own"),
    (during("forward(L, L)"), "x.yaml:15: states.A.during: forward(L, L): a message cannot be "
                              "forwarded to itself; send it again with send()"),
    (during("forward(L, inp)"), "x.yaml:15: states.A.during: forward(L, inp): 'inp' is an input "
                                "message; forward to a local or output message"),
    # a double priority forwarded to an int priority queue (no implicit double -> int)
    (BASE.replace("  x:   {scope: local, type: int}\n", "  x:   {scope: local, type: int}\n  D:   "
                  "{scope: local, type: int, message: {queue: priority, priority: {type: double}}}"
                  "\n").replace("      x = 1\n", "      forward(D, Q)\n"),
     "x.yaml:16: states.A.during: forward(D, Q): 'D' has double priorities, 'Q' int ones; "
     "declare Q's priority type: double (a double does not become an int)"),
    (BASE.replace("event: M, condition", "event: out, condition"),
     "x.yaml:17: states.A.transitions[0].event: 'out' is an output message: it is sent, and "
     "cannot trigger a transition"),
    (BASE.replace("    during: |\n      x = 1\n", "    on: [{when: out, do: x = 2}]\n"),
     "x.yaml:14: states.A.on[0].when: 'out' is an output message: it is sent, and cannot "
     "trigger an action"),
])
def test_message_errors(text: str, want: str) -> None:
    assert load_errors(text) == [want]


def test_message_operations_are_allowed_in_functions() -> None:
    """Unlike send(E) of an event, message operations run no broadcast (design 16.6, this
    implementation's choice): a function may send, receive, discard and forward."""
    text = BASE.replace("default: A\n", """\
functions:
  move:
    body: |
      if receive(L):
          forward(L, out)
      Q.data = 2
      Q.priority = 1
      send(Q)
default: A
""")
    m = load_text(text)
    body = m.functions[0].body.stmts
    assert isinstance(body[0], ir.If) and isinstance(body[0].body[0], ir.Forward)
    assert isinstance(body[-1], ir.Enqueue)


def test_the_tick_work_bound_counts_each_message_operation_by_its_capacity() -> None:
    """A send shifts its queue: the static bound of a tick (max_tick_operations) counts a
    message operation as its capacity, so a loop of sends into a huge queue is refused at load
    (and the capacity parameter is one the bound depends on, checked again when it is set)."""
    text = """\
chart: w
sample_time: 1
data:
  Q: {scope: local, type: int, message: {capacity: n}}
  n: {scope: parameter, type: int, initial: 100000}
functions:
  fill:
    body: |
      for i in range(1000):
          send(Q)
default: A
states:
  A: {during: fill()}
"""
    assert load_errors(text) == [
        "x.yaml:13: states.A.during: limit max_tick_operations (10000000) exceeded: a tick in "
        "state A may run 100002003 operations (A.during; the loop at line 9 runs 1000 times)"]
    small = load_text(text.replace("initial: 100000", "initial: 10"))
    from ncs_fsm.chart.lang.work import work_params
    assert work_params(small) == ("n",)
