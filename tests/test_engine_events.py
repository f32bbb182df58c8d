"""The interpreted reference engine with events (docs/design/events-junctions-messages.md 7, 10).

Focused checks of ``ncs_fsm/engine/tree_dispatch.py`` and the early returns in ``tree.py``:
directed and undirected ``send`` (MathWorks "Broadcast Local Events to Synchronize Parallel
States", https://www.mathworks.com/help/stateflow/ug/broadcasting-events-to-synchronize-states.html,
and "Directed Event Broadcasting"), early return in each kind of action ("Early Return Logic for
Event Broadcasts", https://www.mathworks.com/help/stateflow/ug/early-return-logic-for-event-
broadcasts.html), ``on E`` and event counters with ``after(n, E)`` ("Control Chart Execution by
Using Temporal Logic", https://www.mathworks.com/help/stateflow/ug/using-temporal-logic-in-state-
actions-and-transitions.html), the depth limit (section 13.1) and the events a caller may give.
"""

from __future__ import annotations

import pytest
from conftest import load_text

from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.engine.interp import ChartRuntimeError
from ncs_fsm.engine.random import stream_key, u01
from ncs_fsm.errors import ParameterError


def _inst(text: str) -> ChartInstance:
    return ChartInstance(load_text(text))


V01 = """\
chart: dbe
sample_time: 1
decomposition: parallel
events: {E_one: {scope: local}}
data: {data1: {scope: input, type: int}}
states:
  A:
    default: A1
    states:
      A1:
        exit: pass
        transitions: [{to: A2, condition: data1 == 1, condition_action: "send(E_one, B)"}]
      A2: {entry: pass}
  B:
    default: B1
    states:
      B1:
        exit: pass
        transitions: [{to: B2, event: E_one}]
      B2: {entry: pass}
"""


def test_directed_send_from_condition_action_v01() -> None:
    inst = _inst(V01)
    inst.step_record()
    rec = inst.step_record({"data1": 1})
    assert rec.actions == ("A.A1->A.A2.condition_action", "send(E_one, B)", "B.B1.exit",
                           "B.B2.entry", "A.A1.exit", "A.A2.entry")
    assert rec.state_after == "A.A2 | B.B2"
    assert rec.fired_all == ("B.B1 -> B.B2 E_one", "A.A1 -> A.A2 [data1 == 1]")


V03 = """\
chart: v03
sample_time: 1
events: {E: {scope: local}}
default: X
states:
  X: {during: "send(E, Y)"}
  Y: {transitions: [{to: X, event: E}]}
"""


def test_directed_send_to_inactive_state_does_nothing_v03() -> None:
    inst = _inst(V03)
    inst.step_record()
    rec = inst.step_record()
    assert rec.actions == ("X.during", "send(E, Y)")
    assert rec.state_after == "X" and rec.fired is None


V04 = """\
chart: par
sample_time: 1
events: {E_one: {scope: input}, E_two: {scope: local}}
default: A
states:
  A:
    during: pass
    decomposition: parallel
    states:
      A1:
        during: pass
        on: [{when: E_one, do: "send(E_two)"}]
        default: A1a
        states:
          A1a: {exit: pass, transitions: [{to: A1b, event: E_one}]}
          A1b: {entry: pass}
      A2:
        during: pass
        default: A2a
        states:
          A2a: {exit: pass, transitions: [{to: A2b, event: E_two}]}
          A2b: {entry: pass}
"""


def test_undirected_send_from_on_v04() -> None:
    inst = _inst(V04)
    inst.step_record()
    quiet = inst.step_record()  # without E_one the on item does not run
    assert quiet.actions == ("A.during", "A.A1.during", "A.A2.during")
    rec = inst.step_record(events=["E_one"])
    assert rec.actions == ("A.during", "A.A1.during", "A.A1.on[0]", "send(E_two)", "A.during",
                           "A.A1.during", "A.A2.during", "A.A2.A2a.exit", "A.A2.A2b.entry",
                           "A.A1.A1a.exit", "A.A1.A1b.entry", "A.A2.during")
    assert rec.state_after == "A.A1.A1b | A.A2.A2b"


V06 = """\
chart: erl
sample_time: 1
events: {E: {scope: input}, F: {scope: local}}
data: {x: {scope: output, type: int, initial: 0}}
default: A
states:
  A:
    exit: pass
    transitions:
      - {to: B, event: E, condition_action: "send(F)\\nx = 1"}
      - {to: C, event: F}
  B: {entry: pass}
  C: {entry: pass}
"""


def test_early_return_condition_action_v06() -> None:
    inst = _inst(V06)
    inst.step_record()
    rec = inst.step_record(events=["E"])
    assert rec.actions == ("A->B.condition_action", "send(F)", "A.exit", "C.entry",
                           "A->B.condition_action.return")
    assert rec.state_after == "C" and rec.fired == "A -> C F"
    assert inst.get("x") == 0


V07 = """\
chart: v07
sample_time: 1
events: {go: {scope: input}, F: {scope: local}}
data: {y: {scope: output, type: int, initial: 0}}
default: A
states:
  A:
    exit: pass
    transitions: [{to: B, event: go}]
  B:
    entry: "send(F)\\ny = 1"
    exit: pass
    default: B1
    states:
      B1: {entry: pass}
    transitions: [{to: C, event: F}]
  C: {entry: pass}
"""


def test_early_return_entry_v07() -> None:
    inst = _inst(V07)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    assert rec.actions == ("A.exit", "B.entry", "send(F)", "B.exit", "C.entry", "B.entry.return")
    assert rec.state_after == "C" and inst.get("y") == 0
    assert rec.fired_all == ("B -> C F", "A -> B go")  # A -> B was taken: the inner one first


V08 = """\
chart: v08
sample_time: 1
events: {F: {scope: local}}
data: {x: {scope: output, type: int, initial: 0}}
default: A
states:
  A:
    default: A1
    exit: pass
    during: "send(F)\\nx = 1"
    inner: [{to: A2}]
    states:
      A1: {exit: pass}
      A2: {entry: pass}
    transitions: [{to: B, event: F}]
  B: {entry: pass}
"""


def test_early_return_during_v08() -> None:
    inst = _inst(V08)
    inst.step_record()
    rec = inst.step_record()
    assert rec.actions == ("A.during", "send(F)", "A.A1.exit", "A.exit", "B.entry",
                           "A.during.return")
    assert rec.state_after == "B" and inst.get("x") == 0


V09 = """\
chart: v09
sample_time: 1
events: {go: {scope: input}, F: {scope: local}}
default: P
states:
  P:
    default: A
    exit: pass
    transitions: [{to: Q, event: F}]
    states:
      A:
        exit: pass
        transitions: [{to: B, event: go, action: "send(F)"}]
      B: {entry: pass}
  Q: {entry: pass}
"""


def test_early_return_transition_action_v09() -> None:
    inst = _inst(V09)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    assert rec.actions == ("P.A.exit", "P.A->P.B.action", "send(F)", "P.exit", "Q.entry",
                           "P.A->P.B.action.return")
    assert rec.state_after == "Q" and rec.fired_all == ("P -> Q F",)  # P.A -> P.B abandoned


EXIT_RETURN = """\
chart: exret
sample_time: 1
events: {go: {scope: input}, F: {scope: local}}
data: {x: {scope: output, type: int, initial: 0}}
default: A
states:
  A:
    exit: "if x == 0:\\n    x = 2\\n    send(F)\\nx += 1"
    transitions:
      - {to: B, event: go, action: "x = 5"}
      - {to: C, event: F}
  B: {entry: pass}
  C: {entry: pass}
"""


def test_early_return_exit_abandons_the_transition() -> None:
    """Design 7.2, exit row: the rest of the exit, the transition's action and entries are
    skipped; the state stays as the broadcast left it."""
    inst = _inst(EXIT_RETURN)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    # inside the dispatch of F, A -> C fires: A's exit runs again (x is 2: no second send)
    assert rec.actions == ("A.exit", "send(F)", "A.exit", "C.entry", "A.exit.return")
    assert rec.state_after == "C" and rec.fired == "A -> C F"
    assert inst.get("x") == 3  # the inner exit's x += 1 ran, the outer one's and x = 5 did not


V10 = """\
chart: v10
sample_time: 1
decomposition: parallel
events: {go: {scope: input}, F: {scope: local}}
data: {n: {scope: output, type: int, initial: 0}}
states:
  R1:
    default: A
    states:
      A: {on: [{when: go, do: "send(F)\\nn += 1"}]}
  R2:
    default: X
    states:
      X: {exit: pass, transitions: [{to: Y, event: F}]}
      Y: {entry: pass}
"""


def test_no_early_return_when_the_sender_stays_active_v10() -> None:
    inst = _inst(V10)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    assert rec.actions == ("R1.A.on[0]", "send(F)", "R2.X.exit", "R2.Y.entry")
    assert inst.get("n") == 1


V13 = """\
chart: v13
sample_time: 1
events: {E: {scope: input}, again: {scope: input}}
default: A
states:
  A:
    on: [{when: "after(3, E)", do: pass}]
    transitions: [{to: A, event: again}]
"""


def test_on_after_n_event_and_counter_reset_v13() -> None:
    inst = _inst(V13)
    inst.step_record()
    plan = [["E"], ["E"], ["E"], ["E"], [], ["E", "again"], ["E"], ["E"], ["E"]]
    runs = [k for k, ev in enumerate(plan, start=1)
            if "A.on[0]" in inst.step_record(events=ev).actions]
    assert runs == [3, 4, 9]


V15 = """\
chart: v15
sample_time: 1
events: {E: {scope: input}}
data: {y: {scope: output, type: int, initial: 0}, z: {scope: output, type: int, initial: 0}}
default: A
states:
  A:
    on:
      - {when: E, do: "y = temporalCount(E)"}
      - {when: "every(2, E)", do: "z += 1"}
"""


def test_temporal_count_and_every_event_v15() -> None:
    inst = _inst(V15)
    inst.step_record()
    ys, zs = [], []
    for ev in (["E"], ["E"], [], ["E"], ["E"]):
        inst.step_record(events=ev)
        ys.append(inst.get("y"))
        zs.append(inst.get("z"))
    assert ys == [1, 2, 2, 3, 4]
    assert zs == [0, 1, 1, 1, 2]


LOCAL_COUNT = """\
chart: lc
sample_time: 1
decomposition: parallel
events: {go: {scope: input}, E: {scope: local}}
data: {y: {scope: output, type: int, initial: 0}, tc: {scope: output, type: int, initial: 0}}
states:
  S:
    default: A
    states:
      A: {on: [{when: go, do: "send(E, R)\\nsend(E, R)"}]}
  R:
    default: B
    states:
      B:
        during: "y = temporalCount(E)\\ntc = temporalCount(tick)"
        on: [{when: "every(2, tick)", do: pass}]
        transitions: [{to: C, event: "after(3, E)"}]
      C: {entry: pass}
"""


def test_local_event_counter_and_trigger_notation() -> None:
    """A local event sent twice in one tick counts twice (V15's last sentence); tick counters
    and tick ``on`` items grow and run in the main dispatch only (design 7.1)."""
    inst = _inst(LOCAL_COUNT)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    # the directed dispatches execute R (and B): B's during runs; B's tick counter and its
    # every(2, tick) item only in the main dispatch (tick 1: counter 1, the item does not run)
    assert rec.actions == ("S.A.on[0]", "send(E, R)", "R.B.during", "send(E, R)", "R.B.during",
                           "R.B.during")
    assert inst.get("y") == 2 and inst.get("tc") == 1
    rec = inst.step_record(events=["go"])  # the third E: B -> C fires inside the dispatch
    assert rec.actions == ("S.A.on[0]", "send(E, R)", "R.C.entry", "send(E, R)")
    assert rec.state_after == "S.A | R.C" and rec.fired == "R.B -> R.C E [after(3, E)]"
    again = _inst(LOCAL_COUNT)
    again.step_record()
    again.step_record()  # without go: nothing sent, tick counter 1
    rec = again.step_record()
    assert rec.actions == ("R.B.during", "R.B.on[0]") and again.get("tc") == 2


V42 = """\
chart: rec
sample_time: 1
events: {E: {scope: local}}
default: A
states:
  A:
    entry: send(E)
    on: [{when: E, do: "send(E)"}]
"""


def test_broadcast_depth_limit_v42() -> None:
    inst = _inst(V42)
    with pytest.raises(ChartRuntimeError) as info:
        inst.step_record()
    text = str(info.value)
    assert "limit max_broadcast_depth (16) exceeded" in text
    assert "in A.on[0]" in text and "send(E)" in text and "tick 0" in text


def test_depth_16_is_allowed() -> None:
    chain = "\n".join(f"  S{i}: {{on: [{{when: E{i}, do: \"send(E{i + 1})\"}}]}}"
                      for i in range(15))
    events = ", ".join(f"E{i}: {{scope: local}}" for i in range(17))
    text = (f"chart: deep\nsample_time: 1\ndecomposition: parallel\nevents: {{go: {{scope: "
            f"input}}, {events}}}\nstates:\n  T: {{on: [{{when: go, do: \"send(E0)\"}}]}}\n"
            + chain + "\n")
    inst = _inst(text)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    # T's send is depth 1, S14's (E15) depth 16: the deepest allowed
    assert rec.actions.count("send(E15)") == 1 and "S14.on[0]" in rec.actions


def test_undeclared_and_local_events_are_refused() -> None:
    inst = _inst(V06)
    inst.step_record()
    with pytest.raises(ParameterError, match="has no input event 'EE'; did you mean 'E'"):
        inst.step_record(events=["EE"])
    with pytest.raises(ParameterError, match="event 'F' is local"):
        inst.step(events=["F"])
    plain = _inst("chart: p\nsample_time: 1\ndefault: A\nstates:\n  A: {}\n")
    with pytest.raises(ParameterError, match="no input event 'go'"):
        plain.step(events=["go"])
    assert inst.state == "A"  # nothing ran


DEFAULT_RETURN = """\
chart: dret
sample_time: 1
events: {go: {scope: input}, F: {scope: local}}
default: A
states:
  A: {transitions: [{to: P, event: go}]}
  P:
    default: {to: P1, action: "send(F)"}
    transitions: [{to: Q, event: F}]
    states:
      P1: {entry: pass}
  Q: {entry: pass}
"""


def test_early_return_default_action() -> None:
    """Design 7.2, entry row: X's default action counts as part of X's entry; P left inside the
    broadcast, P.P1 is never entered."""
    inst = _inst(DEFAULT_RETURN)
    inst.step_record()
    rec = inst.step_record(events=["go"])
    assert rec.actions == ("P.default.action", "send(F)", "Q.entry", "P.default.action.return")
    assert rec.state_after == "Q" and rec.fired_all == ("P -> Q F", "A -> P go")


DRAWS = """\
chart: draws
sample_time: 1
decomposition: parallel
events: {go: {scope: input}, F: {scope: local}}
data: {a: {scope: output, type: double}, b: {scope: output, type: double}}
states:
  R1:
    default: A
    states:
      A: {on: [{when: go, do: "send(F, R2)"}]}
  R2:
    default: B
    states:
      B: {during: "a = b\\nb = rand()"}
"""


def test_random_occurrences_continue_across_dispatches() -> None:
    """Design 13.2: one call site drawn inside a broadcast and then in the main dispatch takes
    occurrences 0 and 1 of that tick."""
    inst = ChartInstance(load_text(DRAWS), seed=3)
    inst.step_record()
    inst.step_record(events=["go"])
    key = stream_key(3, "draws")
    assert inst.get("a") == u01(key, 1, 0, 0, 0)
    assert inst.get("b") == u01(key, 1, 0, 1, 0)
    inst.step_record()  # no broadcast: occurrence 0 of tick 2
    assert inst.get("b") == u01(key, 2, 0, 0, 0)


ORDERED = """\
chart: ordered
sample_time: 1
decomposition: parallel
states:
  R1:
    order: 2
    entry: pass
  R2:
    order: 1
    entry: pass
"""


def test_parallel_top_level_entry_in_order() -> None:
    """A parallel chart's top level is entered in execution order (``order:``), every child:
    the entry loop's guard against a broadcast leaving the parent does not apply to it."""
    rec = _inst(ORDERED).step_record()
    assert rec.actions == ("R2.entry", "R1.entry") and rec.state_after == "R2 | R1"
