"""Conformance with Stateflow's documented semantics of messages (issue #13, messages part).

One test per worked example V35-V41 of docs/design/events-junctions-messages.md section 4.8
(V39's relay chart here; its two-chart diagram over a wire, at one rate and with a faster
receiver, is in tests/test_diagram_messages.py with the other wire tests). Each docstring
names the MathWorks page(s) it reproduces and whether the example is *complete* (the page
walks through every step), *adapted* or *rule* (a chart made for the test from a rule the page
states).

Every test runs on the three paths through the ``engine`` fixture: the interpreted reference
engine, the batch engine with 3 lanes (each lane must reproduce the expected ticks) and the
IR-scalar path. A tick is asserted in full: configuration before, the ordered action labels
(``receive(M)`` when a message leaves M's queue, not when a valid one is used again;
``send(M)``, ``discard(M)``, ``forward(M, N)``, ``drop(M)``), the fired labels and the
configuration after. Input messages are given before a tick, as lists of data values
(``Step(messages={"M": [3, 5]})``).
"""

from __future__ import annotations

import pytest
from statechart_helpers import ENGINES, D, N, Step, Tick, check, run_lanes

from ncs_fsm.engine.failures import ChartRuntimeError


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


def out(result: list[list[Tick]], name: str, lane: int = 0) -> list[object]:
    """The output ``name`` after each tick of one lane."""
    return [t.outputs[name] for t in result[lane]]


def msg(**messages: list[object]) -> Step:
    return Step(messages=dict(messages))


# ------------------------------------------------------------------------- V35
V35 = """\
chart: receiver1
sample_time: 1
data:
  M: {scope: input, type: int, message: {queue: fifo, capacity: 4}}
default: A
states:
  A: {exit: pass, transitions: [{to: B, event: M, condition: M.data == 5}]}
  B: {entry: pass}
"""


def test_v35_a_trigger_removes_the_message_even_when_the_guard_fails(engine: str) -> None:
    """V35, complete. LIFE "When a Message Is Removed from the Input Queue"
    https://www.mathworks.com/help/stateflow/examples/lifetime-of-stateflow-messages.html
    (E40): message 3 arrives at tick 0; at tick 1 the trigger ``M[M.data == 5]`` removes it
    although the guard is false (it is destroyed at the end of tick 1, so the queue stays
    empty); message 5 arrives at tick 3 and A -> B is taken."""
    check(engine, V35, [msg(M=[3]), Step(), Step(), msg(M=[5])],
          [(None, N, D, "A"),
           ("A", ("receive(M)",), N, "A"),
           ("A", N, N, "A"),
           ("A", ("receive(M)", "A.exit", "B.entry"), ("A -> B M [M.data == 5]",), "B")])


# ------------------------------------------------------------------------- V36
V36 = """\
chart: receiver2
sample_time: 1
decomposition: parallel
data:
  M: {scope: input, type: int, message: {queue: fifo, capacity: 4}}
  n: {scope: output, type: int}
functions:
  tally: {body: "n = length(M)"}
states:
  R1:
    default: X1
    states:
      X1: {exit: pass, transitions: [{to: Y1, event: M, condition: M.data == 3}]}
      Y1: {entry: tally()}
  R2:
    default: X2
    states:
      X2: {exit: pass, transitions: [{to: Y2, event: M, condition: M.data == 3}]}
      Y2: {entry: tally()}
"""


def test_v36_several_triggers_in_one_tick_share_the_valid_message(engine: str) -> None:
    """V36, adapted (the page's continuation about B in the same step was cut off; two
    parallel receivers stand for its several triggers). LIFE "Evaluating Multiple Message
    Triggers in the Same Time Step"
    https://www.mathworks.com/help/stateflow/examples/lifetime-of-stateflow-messages.html
    and MSG https://mathworks.com/help/stateflow/ug/message-syntax-in-charts.html (E41): the
    first trigger evaluated in the tick removes message 3; the second uses that valid message
    and removes nothing, so 5 stays queued (length 1) and is not taken at tick 2, where no
    state evaluates M."""
    result = check(engine, V36, [msg(M=[3, 5]), Step(), Step()],
                   [(None, N, D, "R1.X1 | R2.X2"),
                    ("R1.X1 | R2.X2",
                     ("receive(M)", "R1.X1.exit", "R1.Y1.entry", "R2.X2.exit", "R2.Y2.entry"),
                     ("R1.X1 -> R1.Y1 M [M.data == 3]", "R2.X2 -> R2.Y2 M [M.data == 3]"),
                     "R1.Y1 | R2.Y2"),
                    ("R1.Y1 | R2.Y2", N, N, "R1.Y1 | R2.Y2")])
    assert out(result, "n") == [0, 1, 1]


# ------------------------------------------------------------------------- V37
V37 = """\
chart: drain
sample_time: 1
data:
  M: {scope: input, type: int, message: {queue: fifo, capacity: 8}}
  v: {scope: output, type: bool}
  n: {scope: output, type: int}
  x: {scope: output, type: int}
functions:
  drain:
    body: |
      for k in range(3):
          if receive(M) and M.data == 3:
              discard(M)
default: A
states:
  A:
    during: |
      drain()
      v = isvalid(M)
      n = length(M)
      if v:
          x = M.data
"""


def test_v37_receive_discard_and_receive_again_in_one_tick(engine: str) -> None:
    """V37, rule. RCV https://uk.mathworks.com/help/stateflow/ref/receive.html and DSC
    https://uk.mathworks.com/help/stateflow/ref/discard.html (E39, E42): after a discard the
    chart may remove another message in the same time step; a valid message is used again
    without removing one. Queue [3, 3, 6]: two messages 3 are received and discarded, the third
    receive takes 6, which stays valid to the end of the tick (and is destroyed then)."""
    result = check(engine, V37, [Step(), msg(M=[3, 3, 6]), Step()],
                   [(None, N, D, "A"),
                    ("A", ("A.during", "receive(M)", "discard(M)", "receive(M)", "discard(M)",
                           "receive(M)"), N, "A"),
                    ("A", ("A.during",), N, "A")])
    assert out(result, "v") == [False, True, False]
    assert out(result, "n") == [0, 0, 0]
    assert out(result, "x") == [0, 6, 6]


# ------------------------------------------------------------------------- V38
V38 = """\
chart: isvalid_parallel
sample_time: 1
decomposition: parallel
data:
  M: {scope: input, type: int, message: {queue: fifo, capacity: 4}}
states:
  A:
    during: |
      if receive(M):
          if M.data == 3:
              discard(M)
  B:
    during: |
      if isvalid(M):
          if M.data == 6:
              discard(M)
"""


def test_v38_isvalid_across_parallel_states(engine: str) -> None:
    """V38, complete as to the rule. ISV https://uk.mathworks.com/help/stateflow/ref/isvalid.html
    (E43): isvalid(M) is true when the chart removed M from its queue and neither forwarded nor
    discarded it. A receives; B, running after A in the same tick, sees the message A kept (6)
    and discards it; one that A discarded (3) is no longer valid in B."""
    check(engine, V38, [Step(), msg(M=[6]), msg(M=[3]), Step()],
          [(None, N, D, "A | B"),
           ("A | B", ("A.during", "receive(M)", "B.during", "discard(M)"), N, "A | B"),
           ("A | B", ("A.during", "receive(M)", "discard(M)", "B.during"), N, "A | B"),
           ("A | B", ("A.during", "B.during"), N, "A | B")])


# ------------------------------------------------------------------------- V39
V39_RELAY = """\
chart: relay
sample_time: 1
data:
  inp: {scope: input, type: packet, message: {queue: fifo, capacity: 8}}
  fwd: {scope: output, type: packet, message: {capacity: 2}}
  n:   {scope: output, type: int, initial: -1}
  got: {scope: output, type: int}
default: A
states:
  A:
    on: [{when: inp, do: "n = length(inp)\\ngot += 1\\nforward(inp, fwd)"}]
"""


def test_v39_length_and_forward_of_the_relay(engine: str) -> None:
    """V39, rule (the relay chart of the design's two-chart diagram, fed here with what src
    sends: message k-1 at tick k; the diagram itself runs in tests/test_diagram_messages.py).
    LEN https://uk.mathworks.com/help/stateflow/ref/length.html (the messages left in the queue
    after the receive: 0) and FWD https://uk.mathworks.com/help/stateflow/ref/forward.html
    (E42, E43): each tick the ``on inp`` item receives the message and forwards it to the output
    message ``fwd``."""
    pkt = [(float(k), 0.0, k, True) for k in range(4)]
    fwd = ("receive(inp)", "A.on[0]", "forward(inp, fwd)")
    result = check(engine, V39_RELAY, [Step()] + [msg(inp=[p]) for p in pkt[:3]],
                   [(None, N, D, "A"), ("A", fwd, N, "A"), ("A", fwd, N, "A"),
                    ("A", fwd, N, "A")])
    assert out(result, "n") == [-1, 0, 0, 0]
    assert out(result, "got") == [0, 1, 2, 3]
    if engine == "interp":  # the frame of the output message holds the tick's message
        frames = out(result, "fwd")
        assert [f.seq[f.valid].tolist() for f in frames] == [[], [0], [1], [2]]


# ------------------------------------------------------------------------- V40
def v40(queue: str, values: tuple[int, ...], prio: str = "") -> str:
    sends = "".join(f"      Q.data = {v}\n" + (f"      Q.priority = {v}\n" if prio else "")
                    + "      send(Q)\n" for v in values)
    return f"""\
chart: queues
sample_time: 1
data:
  Q: {{scope: local, type: int, message: {{queue: {queue}, capacity: 2{prio}}}}}
  a: {{scope: output, type: int, initial: -1}}
  b: {{scope: output, type: int, initial: -1}}
  c: {{scope: output, type: int, initial: -1}}
  lost: {{scope: output, type: int}}
functions:
  drain:
    body: |
      if receive(Q):
          a = Q.data
          discard(Q)
      if receive(Q):
          b = Q.data
          discard(Q)
      if receive(Q):
          c = Q.data
          discard(Q)
      lost = dropped(Q)
default: A
states:
  A:
    entry: |
{sends}    during: drain()
"""


ENTRY = ("A.entry", "send(Q)", "send(Q)", "send(Q)", "drop(Q)")
DRAIN = ("A.during", "receive(Q)", "discard(Q)", "receive(Q)", "discard(Q)")


@pytest.mark.parametrize(("queue", "values", "prio", "want"), [
    ("fifo", (1, 2, 3), "", (1, 2)),
    ("lifo", (1, 2, 3), "", (2, 1)),
    ("priority", (3, 1, 2), ", priority: {type: int, order: ascending}", (1, 3)),
    ("priority", (3, 1, 2), ", priority: {type: int, order: descending}", (3, 1)),
])
def test_v40_queue_kinds_capacity_and_overflow(engine: str, queue: str, values: tuple[int, ...],
                                               prio: str, want: tuple[int, int]) -> None:
    """V40, rule. QB https://mathworks.com/help/simulink/slref/queue.html, QBU
    https://mathworks.com/help/simulink/ug/use-a-queue-block-to-manage-messages.html (FIFO: the
    oldest departs first; LIFO: the newest; priority: sorted by priority) and SEND "Tips"
    https://uk.mathworks.com/help/stateflow/ref/send.html (an internal queue that is full
    drops the new message) (E36, E37). Capacity 2, three sends: the third is dropped
    (``drop(Q)``, ``dropped(Q) == 1``); the two kept leave in the queue's order."""
    result = check(engine, v40(queue, values, prio), [Step(), Step()],
                   [(None, ENTRY, D, "A"), ("A", DRAIN, N, "A")])
    assert (out(result, "a")[1], out(result, "b")[1], out(result, "c")[1]) == (*want, -1)
    assert out(result, "lost") == [0, 1]


TIES = """\
chart: ties
sample_time: 1
data:
  Q: {scope: local, type: int, message: {queue: priority, capacity: 4,
                                         priority: {type: double, order: ascending}}}
  a: {scope: output, type: int}
  b: {scope: output, type: int}
  c: {scope: output, type: int}
functions:
  put:
    inputs: {d: int, p: double}
    body: |
      Q.data = d
      Q.priority = p
      send(Q)
  take:
    outputs: {d: int}
    body: |
      d = -1
      if receive(Q):
          d = Q.data
          discard(Q)
default: A
states:
  A:
    entry: "put(10, 1.5)\\nput(20, 0.5)\\nput(30, 1.5)"
    during: "a = take()\\nb = take()\\nc = take()"
"""


def test_v40_priority_ties_leave_in_arrival_order(engine: str) -> None:
    """V40 (its last sentence), rule: QB https://mathworks.com/help/simulink/slref/queue.html
    sorts a priority queue by priority; among equal priorities our queue keeps arrival order
    (design 7.7). Priorities 1.5, 0.5, 1.5: data 20 first, then 10 and 30 in the order sent."""
    result = check(engine, TIES, [Step(), Step()],
                   [(None, ("A.entry", "send(Q)", "send(Q)", "send(Q)"), D, "A"),
                    ("A", ("A.during", "receive(Q)", "discard(Q)", "receive(Q)", "discard(Q)",
                           "receive(Q)", "discard(Q)"), N, "A")])
    assert (out(result, "a")[1], out(result, "b")[1], out(result, "c")[1]) == (20, 10, 30)


# ------------------------------------------------------------------------- V41
V41 = """\
chart: lifetime
sample_time: 1
data:
  M: {scope: input, type: int, message: {queue: fifo, capacity: 2}}
  x: {scope: output, type: int}
  v0: {scope: output, type: bool, initial: true}
states:
  A:
    during: |
      v0 = isvalid(M)
      if receive(M):
          x = M.data
default: A
"""


def test_v41_a_valid_message_is_destroyed_at_the_end_of_the_tick(engine: str) -> None:
    """V41, complete as to the rule. MSG https://mathworks.com/help/stateflow/ug/message-syntax-in-charts.html
    (E39: the chart destroys all valid messages at the end of the time step). Tick 1 receives
    7; at tick 2, with an empty queue, M is no longer valid before any receive, receive(M) is
    false and x keeps 7."""
    result = check(engine, V41, [Step(), msg(M=[7]), Step()],
                   [(None, N, D, "A"),
                    ("A", ("A.during", "receive(M)"), N, "A"),
                    ("A", ("A.during",), N, "A")])
    assert out(result, "x") == [0, 7, 7]
    assert out(result, "v0") == [True, False, False]


# ------------------------------------------------------------------- errors and forward
FORWARD = """\
chart: fwd
sample_time: 1
data:
  M: {scope: input, type: int, message: {queue: lifo, capacity: 3}}
  L: {scope: local, type: int, message: {capacity: 1}}
  x: {scope: output, type: int}
states:
  A:
    on: [{when: M, do: "forward(M, L)\\nforward(M, L)"}]
    during: |
      if receive(L):
          x = L.data
default: A
"""


def test_forward_then_the_message_is_no_longer_valid(engine: str) -> None:
    """FWD https://uk.mathworks.com/help/stateflow/ref/forward.html (E42): forward(M_in,
    M_out) forwards a valid message, which then is no longer valid: the second forward of the
    same tick fails with a run-time error naming the message (and, in the batch engine, the
    lane). ``on M`` (an ``on`` item triggered by a message) removes the message when its
    ``when`` is tested, before the item's label."""
    ok = FORWARD.replace('"forward(M, L)\\nforward(M, L)"', '"forward(M, L)"')
    result = check(engine, ok, [Step(), msg(M=[4, 9]), Step()],
                   [(None, N, D, "A"),
                    ("A", ("A.during", "receive(M)", "A.on[0]", "forward(M, L)"), N, "A"),
                    ("A", ("A.during", "receive(L)", "receive(M)", "A.on[0]",
                           "forward(M, L)"), N, "A")])
    assert out(result, "x") == [0, 0, 9]  # LIFO: 9 (the newest) first
    for lanes in ([[Step(), msg(M=[1])]], [[Step(), msg(M=[1])]] * 2):
        with pytest.raises(Exception) as err:
            run_lanes(engine, FORWARD, lanes)
        assert "forward(M): message 'M' is not valid (receive it first)" in str(err.value)
        assert "tick 1" in str(err.value)


def test_reading_the_data_of_a_message_that_is_not_valid_fails(engine: str) -> None:
    """MOP "Access Message Data" https://www.mathworks.com/help/stateflow/ug/message-operations.html:
    the data of a message still in the queue, or discarded, cannot be accessed (design 7.7: a
    run-time error)."""
    text = V41.replace("      v0 = isvalid(M)\n", "      v0 = M.data == 1\n")
    with pytest.raises(Exception) as err:
        run_lanes(engine, text, [[Step(), msg(M=[7])]])
    assert "message 'M' is not valid (receive it first)" in str(err.value)
    assert "A.during" in str(err.value)


# ------------------------------------------------------------ messages and broadcasts
WITH_EVENTS = """\
chart: me
sample_time: 1
decomposition: parallel
events: {E: {scope: local}}
data:
  M: {scope: input, type: int, message: {capacity: 4}}
  Q: {scope: local, type: int, message: {queue: lifo, capacity: 2}}
  x: {scope: output, type: int}
states:
  A:
    during: |
      if receive(M):
          Q.data = M.data
          send(Q)
          send(E, B)
  B:
    default: B1
    states:
      B1: {transitions: [{to: B2, event: E, condition: "length(Q) > 0"}]}
      B2:
        entry: |
          if receive(Q):
              x = Q.data
        transitions: [{to: B1, event: Q}]
"""


def test_a_message_sent_before_a_broadcast_is_there_inside_it(engine: str) -> None:
    """Rule: MSG https://mathworks.com/help/stateflow/ug/message-syntax-in-charts.html (a local
    message goes into the local queue at once; a valid message stays valid to the end of the
    time step) with a directed broadcast (design 7.1): inside the broadcast, B1 sees Q queued and
    B2's entry receives it; back in the main dispatch B2's trigger on Q uses that valid message
    (no second receive) and returns to B1 in the same tick."""
    tick = ("A | B.B1", ("A.during", "receive(M)", "send(Q)", "send(E, B)", "B.B2.entry",
                         "receive(Q)"),
            ("B.B1 -> B.B2 E [length(Q) > 0]", "B.B2 -> B.B1 Q"), "A | B.B1")
    result = check(engine, WITH_EVENTS, [msg(M=[5, 6]), Step(), Step(), msg(M=[7]), Step()],
                   [(None, N, D, "A | B.B1"), tick, tick, tick,
                    ("A | B.B1", ("A.during",), N, "A | B.B1")])
    assert out(result, "x") == [0, 5, 6, 7, 7]


# ------------------------------------------------------------- a nan priority at send
_NAN_DATA = """\
sample_time: 1
data:
  p: {scope: input, type: double}
  Q: {scope: local, type: int, message: {queue: priority, capacity: 1,
                                         priority: {type: double, order: ascending}}}
"""
NAN_PRIORITY = "chart: nanprio\n" + _NAN_DATA + """\
  lost: {scope: output, type: int}
states:
  A:
    during: |
      if p != 0:
          Q.data = 1
          Q.priority = p
          send(Q)
      lost = dropped(Q)
default: A
"""


def test_a_nan_priority_is_refused_at_send_even_when_the_queue_is_full(engine: str) -> None:
    """Rule (design events-junctions-messages.md 13.2: double priorities are compared in
    IEEE order "with nan rejected at send"; SEND "Tips" https://uk.mathworks.com/help/stateflow/ref/send.html:
    a full internal queue drops the new message): the nan is refused before the queue's
    capacity is looked at, so a send of a nan priority into a full queue is the same run-time
    error as into a non-full one, at the same tick, and the batch engine names the first lane
    that sent it. Regression: the batch engine counted a drop for a full queue (capacity 1
    here) and, with lanes full and not, named the first non-full lane."""
    nan = float("nan")
    full = [Step(), Step({"p": 1.0}), Step({"p": nan})]  # Q full (capacity 1) at tick 2
    empty = [Step(), Step(), Step({"p": nan})]  # Q empty at tick 2
    ok = [Step(), Step({"p": 1.0}), Step({"p": 2.0})]  # tick 2: a drop, no error
    result = run_lanes(engine, NAN_PRIORITY, [ok] * 3 if engine == "batch" else [ok])
    assert out(result, "lost") == [0, 0, 1]
    for lanes, lane in (([full], 0), ([empty], 0), ([ok, full, empty], 1),
                        ([ok, empty, full], 1)):
        with pytest.raises(ChartRuntimeError) as err:
            run_lanes(engine, NAN_PRIORITY, lanes)
        assert "send(Q): the priority is nan" in str(err.value)
        assert "tick 2" in str(err.value)
        if engine == "batch":
            assert f"in lane {lane} " in str(err.value)


FORWARD_NAN = "chart: fwdnan\n" + _NAN_DATA + """\
  F: {scope: local, type: int, message: {queue: fifo, capacity: 1}}
  lost: {scope: output, type: int}
states:
  A:
    during: |
      Q.data = 1
      Q.priority = 0.5
      send(Q)
      if receive(Q):
          Q.priority = p
          forward(Q, F)
      lost = dropped(F)
default: A
"""


@pytest.mark.parametrize("queue", ["fifo", "lifo"])
def test_forward_of_a_nan_priority_to_a_queue_without_priorities(engine: str, queue: str) -> None:
    """Rule (QB https://mathworks.com/help/simulink/slref/queue.html: FIFO and LIFO queues
    order by arrival only; design 7.7: only a priority queue has ``M.priority``): forwarding a
    message whose priority is nan to a full FIFO or LIFO queue (capacity 1, never received)
    carries no priority: a drop, no error. Forwarded to a priority queue, full or not, the nan
    is refused as at send, at the same tick in every engine."""
    nan = float("nan")
    steps = [Step(), Step({"p": nan}), Step({"p": nan})]
    f_queue = "F: {scope: local, type: int, message: {queue: fifo"
    text = FORWARD_NAN.replace(f_queue, f_queue.replace("fifo", queue))
    result = run_lanes(engine, text, [steps] * (3 if engine == "batch" else 1))
    assert out(result, "lost") == [0, 0, 1]  # tick 0 enters A; tick 2: F is full
    to_prio = FORWARD_NAN.replace(f"{f_queue}, capacity: 1}}",
                                  f"{f_queue[:-4]}priority, capacity: 1, "
                                  "priority: {type: double}}")
    assert to_prio != FORWARD_NAN
    for lane, tick in (([Step(), Step({"p": 0.0}), Step({"p": nan})], 2), (steps, 1)):
        with pytest.raises(ChartRuntimeError) as err:  # into a full F, then an empty one
            run_lanes(engine, to_prio, [lane])
        assert "send(F): the priority is nan" in str(err.value)
        assert f"tick {tick}" in str(err.value)
