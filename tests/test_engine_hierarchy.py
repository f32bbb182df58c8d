"""The interpreted reference engine on hierarchical charts (docs/design/hierarchy.md section 7).

Focused checks of the tree walk in ``ncs_fsm/engine/tree.py``: entry and exit order in nested and
parallel states (R5-R7: MathWorks "Steps for Entering a State" / "Exit a State"), the lowest
common proper ancestor of 7.4 (Stateflow's "parent of the transition path"), shallow and deep
history (7.8; "Record State Activity by Using History Junctions"), inner transitions and
``to_history`` (R9; "Inner Transitions"), the parallel guard of 7.6, ``in()`` (7.9; "Check State
Activity by Using the in Operator"), counters per state (7.7; "Control Chart Execution by Using
Temporal Logic"), and the API: ``state``, ``regions()``, ``active()``, ``reset()``,
``TickRecord.fired``/``fired_all``/``transition``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pytest
from conftest import load_text

from ncs_fsm.engine.instance import ChartInstance, TickRecord
from ncs_fsm.engine.interp import ChartRuntimeError
from ncs_fsm.engine.tree import INACTIVE
from ncs_fsm.errors import ParameterError


def _inst(text: str) -> ChartInstance:
    return ChartInstance(load_text(text))


def _run(inst: ChartInstance, steps: Sequence[dict[str, Any]]) -> list[TickRecord]:
    return [inst.step_record(s) for s in steps]


# ---------------------------------------------------------------- entry and exit order
NESTED = """\
chart: nested
sample_time: 1.0
data:
  go: {scope: input, type: bool}
  back: {scope: input, type: bool}
default: P
states:
  P:
    entry: pass
    during: pass
    exit: pass
    default: Q
    transitions:
      - to: /Z
        condition: go
    states:
      Q:
        entry: pass
        during: pass
        exit: pass
        default: A
        states:
          A: {entry: pass, during: pass, exit: pass}
          B: {entry: pass}
  Z:
    entry: pass
    exit: pass
    transitions:
      - to: /P.Q.B
        condition: back
"""


def test_nested_entry_parent_first_exit_child_first() -> None:
    """R5/R7: entry runs parent to child, exit child to parent; a supertransition into a nested
    state enters every level on the way (no default above the target)."""
    inst = _inst(NESTED)
    r0, r1, r2, r3 = _run(inst, [{}, {}, {"go": True}, {"go": False, "back": True}])
    assert (r0.state_before, r0.state_after, r0.fired, r0.fired_all) == \
        (None, "P.Q.A", "default", ("default",))
    assert r0.actions == ("P.entry", "P.Q.entry", "P.Q.A.entry")
    assert r1.actions == ("P.during", "P.Q.during", "P.Q.A.during") and r1.fired is None
    assert r2.actions == ("P.Q.A.exit", "P.Q.exit", "P.exit", "Z.entry")
    assert (r2.fired, r2.transition) == ("P -> Z [go]", 0)
    assert r3.actions == ("Z.exit", "P.entry", "P.Q.entry", "P.Q.B.entry")
    assert r3.state_after == "P.Q.B"


PARALLEL = """\
chart: par
sample_time: 1.0
data:
  leave: {scope: input, type: bool}
  seen: {scope: output, type: int}
default: X
states:
  X:
    entry: pass
    exit: pass
    transitions:
      - to: P.R2.b
  P:
    decomposition: parallel
    entry: pass
    exit: pass
    transitions:
      - to: X
        condition: leave
        action: seen = int(in(P)) + 2 * int(in(P.R1)) + 4 * int(in(P.R3.c))
    states:
      R1:
        order: 3
        entry: pass
        exit: pass
        default: a
        states:
          a: {entry: pass, exit: pass}
      R2:
        order: 1
        entry: pass
        exit: seen = int(in(P.R1)) + 2 * int(in(P.R3))
        default: a
        states:
          a: {entry: pass, exit: pass}
          b: {entry: pass, exit: pass}
      R3:
        order: 2
        entry: pass
        exit: pass
        default: c
        states:
          c: {entry: pass, exit: pass}
"""


def test_parallel_entry_in_order_around_the_target_and_exit_in_reverse() -> None:
    """R6 (R14-ENT example): entering the parallel child R2 at P.R2.b enters P, then the
    children in execution order (R2 1, R3 2, R1 3), R2 by the path, the others by default;
    R7: exiting P exits its children in reverse order, each child's subtree first."""
    inst = _inst(PARALLEL)
    r0, r1, r2 = _run(inst, [{}, {}, {"leave": True}])
    assert r0.state_after == "X"
    assert r1.actions == ("X.exit", "P.entry", "P.R2.entry", "P.R2.b.entry", "P.R3.entry",
                          "P.R3.c.entry", "P.R1.entry", "P.R1.a.entry")
    assert r1.state_after == "P.R2.b | P.R3.c | P.R1.a"  # execution order
    assert r2.actions == ("P.R1.a.exit", "P.R1.exit", "P.R3.c.exit", "P.R3.exit",
                          "P.R2.b.exit", "P.R2.exit", "P.exit", "P->X.action", "X.entry")
    # R2 (the last to exit) saw R1 and R3 already inactive; the action runs after P's exit
    assert r2.outputs["seen"] == 0


def test_in_during_exit_of_parallel_children() -> None:
    """7.3: a state is active during its own exit and inactive once exited; during R2's exit
    R1 and R3 (exited before it) are inactive, and the transition action runs with P and all
    its descendants inactive."""
    text = PARALLEL.replace("action: seen = int(in(P)) + 2 * int(in(P.R1)) + 4 * int(in(P.R3.c))",
                            "action: seen = seen + 100 * int(in(P))")
    text = text.replace("exit: seen = int(in(P.R1)) + 2 * int(in(P.R3))",
                        "exit: seen = int(in(P.R1)) + 2 * int(in(P.R3)) + 4 * int(in(P.R2)) "
                        "+ 8 * int(in(P))")
    inst = _inst(text)
    *_, r2 = _run(inst, [{}, {}, {"leave": True}])
    assert r2.outputs["seen"] == 4 + 8  # R2 itself and P active, R1 and R3 not; then in(P) false


# ---------------------------------------------------------------- 7.4: the LCA
LCA = """\
chart: lca
sample_time: 1.0
data:
  u: {scope: input, type: int}
default: P
states:
  P:
    entry: pass
    during: pass
    exit: pass
    default: A
    transitions:
      - to: P
        condition: u == 1
      - to: P.B
        condition: u == 2
    inner:
      - to: P.B
        condition: u == 3
    states:
      A:
        entry: pass
        exit: pass
        transitions:
          - to: B
            condition: u == 4
          - to: /P
            condition: u == 5
          - to: A
            condition: u == 6
      B:
        entry: pass
        exit: pass
        transitions:
          - to: A
            condition: u == 7
"""


@pytest.mark.parametrize(("t", "actions", "after"), [
    (1, ("P.A.exit", "P.exit", "P.entry", "P.A.entry"), "P.A"),           # P -> P: L = chart
    (2, ("P.A.exit", "P.exit", "P.entry", "P.B.entry"), "P.B"),           # P -> P.B outer
    (3, ("P.during", "P.A.exit", "P.B.entry"), "P.B"),                    # P => P.B inner
    (4, ("P.during", "P.A.exit", "P.B.entry"), "P.B"),                    # P.A -> P.B: L = P
    (5, ("P.during", "P.A.exit", "P.exit", "P.entry", "P.A.entry"), "P.A"),  # child -> parent
    (6, ("P.during", "P.A.exit", "P.A.entry"), "P.A"),                    # self: L = P
])
def test_lowest_common_proper_ancestor(t: int, actions: tuple[str, ...], after: str) -> None:
    """7.4 consequences: a self-transition exits and re-enters; P.A -> P.B exits only P.A;
    P.A -> P exits P and re-enters it; P -> P.B (outer) exits and re-enters P; P => P.B
    (inner) does not exit P (Stateflow: exit the immediate children of the transition's parent,
    GRP steps 5.2-5.4)."""
    inst = _inst(LCA)
    inst.step({"u": 0})
    r = inst.step_record({"u": t})
    assert (r.state_before, r.actions, r.state_after) == ("P.A", actions, after)
    assert len(r.fired_all) == 1


def test_parent_transition_wins_and_child_is_not_tested() -> None:
    """R2 (A2138501): the parent's outer transitions are tested first; when one fires, the
    child does not execute (its condition is not evaluated, its counter does not move)."""
    text = LCA.replace("condition: u == 4", "condition: f() > 0").replace(
        "data:\n", "data:\n  calls: {scope: output, type: int}\n").replace(
        "default: P\n", "functions:\n  f:\n    outputs: r\n    body: |\n      calls += 1\n"
        "      r = 0\ndefault: P\n")
    inst = _inst(text)
    inst.step({"u": 0})
    inst.step({"u": 0})
    assert inst.get("calls") == 1
    r = inst.step_record({"u": 1})
    assert r.fired == "P -> P [u == 1]"
    assert inst.get("calls") == 1


# ---------------------------------------------------------------- history
HISTORY = """\
chart: hist
sample_time: 1.0
data:
  u: {scope: input, type: int}
default: Off
states:
  Off:
    entry: pass
    transitions:
      - to: On
        condition: u == 1
      - to: On.Q.D
        condition: u == 9
  On:
    history: deep
    entry: pass
    default: A
    transitions:
      - to: Off
        condition: u == 2
    states:
      A:
        entry: pass
        transitions:
          - to: Q
            condition: u == 3
      Q:
        entry: pass
        default: C
        transitions:
          - to: A
            condition: u == 5
        states:
          C:
            entry: pass
            transitions:
              - to: D
                condition: u == 4
          D: {entry: pass}
"""


def _history_run(kind: str) -> list[TickRecord]:
    inst = _inst(HISTORY.replace("history: deep", f"history: {kind}"))
    return _run(inst, [{"u": t} for t in (0, 1, 3, 4, 2, 1)])


def test_deep_history_restores_the_configuration_inside() -> None:
    """7.8: deep history restores the configuration active inside On when it was last left."""
    recs = _history_run("deep")
    assert [r.state_after for r in recs] == ["Off", "On.A", "On.Q.C", "On.Q.D", "Off", "On.Q.D"]
    assert recs[-1].actions == ("On.entry", "On.Q.entry", "On.Q.D.entry")


def test_shallow_history_restores_one_level() -> None:
    """R10 (HJ20): a history junction concerns its own level only: On comes back to Q, and Q
    through its default C."""
    recs = _history_run("shallow")
    assert recs[-1].state_after == "On.Q.C"
    assert recs[-1].actions == ("On.entry", "On.Q.entry", "On.Q.C.entry")


def test_explicit_target_ignores_history_and_reset_clears_it() -> None:
    """7.8: an explicit target inside On enters that path; R13-ENT step 5.2: history counts from
    the last initialisation, so reset() forgets it."""
    inst = _inst(HISTORY)
    _run(inst, [{"u": t} for t in (0, 1, 3, 4, 2)])  # On.Q.D remembered, now Off
    inst.reset()
    assert inst.state is None and inst.regions() == {"": None, "On": None, "On.Q": None}
    recs = _run(inst, [{"u": 0}, {"u": 1}])
    assert recs[-1].state_after == "On.A"  # history forgotten: the default
    recs = _run(inst, [{"u": 2}, {"u": 9}])
    assert recs[-1].state_after == "On.Q.D"
    assert recs[-1].actions == ("On.entry", "On.Q.entry", "On.Q.D.entry")


def test_deep_history_restores_parallel_children() -> None:
    """7.8: a deep history entry enters every parallel child, each restored the same way."""
    text = """\
chart: dpar
sample_time: 1.0
data:
  u: {scope: input, type: int}
default: H
states:
  H:
    history: deep
    default: P
    transitions:
      - to: Out
        condition: u == 2
    states:
      P:
        decomposition: parallel
        states:
          R1:
            default: a
            states:
              a:
                transitions:
                  - to: b
                    condition: u == 1
              b: {}
          R2:
            default: x
            states:
              x:
                transitions:
                  - to: y
                    condition: u == 1
              y: {}
  Out:
    transitions:
      - to: H
        condition: u == 3
"""
    inst = _inst(text)
    recs = _run(inst, [{"u": t} for t in (0, 1, 2, 3)])
    assert [r.state_after for r in recs] == ["H.P.R1.a | H.P.R2.x", "H.P.R1.b | H.P.R2.y", "Out",
                                             "H.P.R1.b | H.P.R2.y"]
    assert recs[1].fired == "H.P.R1.a -> H.P.R1.b [u == 1]; H.P.R2.x -> H.P.R2.y [u == 1]"
    assert recs[1].fired_all == ("H.P.R1.a -> H.P.R1.b [u == 1]",
                                 "H.P.R2.x -> H.P.R2.y [u == 1]")
    assert recs[1].transition == 0


# ---------------------------------------------------------------- inner transitions
INNER = """\
chart: inner
sample_time: 1.0
data:
  u: {scope: input, type: int}
default: P
states:
  P:
    history: shallow
    entry: pass
    during: pass
    exit: pass
    default: A
    inner:
      - to: P.A
        condition: u == 1
        action: pass
      - to_history: true
        condition: u == 2
        action: pass
    states:
      A:
        entry: pass
        during: pass
        exit: pass
        inner:
          - to: A
            condition: u == 3
            action: pass
        transitions:
          - to: B
            condition: u == 4
      B:
        entry: pass
        exit: pass
        default: B1
        states:
          B1:
            entry: pass
            transitions:
              - to: B2
                condition: u == 5
          B2: {entry: pass}
"""


def test_inner_transition_to_the_active_child_re_enters_it() -> None:
    """R9 (INN): an inner transition to the active child exits and re-enters it; P is neither
    exited nor entered; its children do not execute in that tick."""
    inst = _inst(INNER)
    inst.step({"u": 0})
    r = inst.step_record({"u": 1})
    assert r.actions == ("P.during", "P.A.exit", "P=>P.A.action", "P.A.entry")
    assert (r.fired, r.transition) == ("P => P.A [u == 1]", 0)


def test_inner_self_loop_of_a_leaf_runs_its_action_only() -> None:
    """C14 (INX "Process One Event"): the leaf's during action, then the inner transition's
    action; no exit, no entry, the counter keeps running."""
    inst = _inst(INNER)
    inst.step({"u": 0})
    inst.step({"u": 0})
    r = inst.step_record({"u": 3})
    assert r.actions == ("P.during", "P.A.during", "P.A=>P.A.action")
    assert r.fired == "P.A => P.A [u == 3]"
    assert inst.s[inst.compiled.slots["P.A::__count"]] == 2


def test_inner_to_history_re_enters_the_active_child() -> None:
    """HJ "Tip": an inner transition to the history junction exits the active substate and
    re-enters it; with shallow history the child comes back through its own default."""
    inst = _inst(INNER)
    recs = _run(inst, [{"u": 0}, {"u": 4}, {"u": 5}, {"u": 2}])
    assert [r.state_after for r in recs] == ["P.A", "P.B.B1", "P.B.B2", "P.B.B1"]
    assert recs[-1].actions == ("P.during", "P.B.exit", "P=>(history).action", "P.B.entry",
                                "P.B.B1.entry")
    assert recs[-1].fired == "P => (history) [u == 2]"
    inst = _inst(INNER.replace("history: shallow", "history: deep"))
    recs = _run(inst, [{"u": 0}, {"u": 4}, {"u": 5}, {"u": 2}])
    assert recs[-1].state_after == "P.B.B2"  # deep: the child comes back as it was
    assert recs[-1].actions == ("P.during", "P.B.exit", "P=>(history).action", "P.B.entry",
                                "P.B.B2.entry")


# ---------------------------------------------------------------- 7.6: the parallel guard
GUARD = """\
chart: guard
sample_time: 1.0
data:
  u: {scope: input, type: int}
  n: {scope: output, type: int}
default: E
states:
  E:
    default: P
    states:
      P:
        decomposition: parallel
        states:
          R1:
            default: a
            states:
              a:
                transitions:
                  - to: /E.P
                    condition: u == 1
                  - to: b
                    condition: u == 2
                  - to: /Out
                    condition: u == 3
              b: {}
          R2:
            during: n += 1
            default: x
            states:
              x: {during: n += 10}
  Out: {}
"""


def test_parallel_guard_skips_siblings_after_a_re_entry() -> None:
    """7.6 (choice): a transition from P's first child that leaves and re-enters P ends the
    tick for P: the second child, just entered, does not execute."""
    inst = _inst(GUARD)
    inst.step({"u": 0})
    assert inst.step({"u": 0})["n"] == 11
    r = inst.step_record({"u": 1})
    assert r.fired == "E.P.R1.a -> E.P [u == 1]"
    assert r.outputs["n"] == 11 and r.actions == ()
    assert inst.step({"u": 0})["n"] == 22  # the re-entered P runs again at the next tick


def test_parallel_guard_skips_siblings_after_an_exit() -> None:
    """7.6: a transition from P's first child that leaves P: the second child (inactive now)
    does not execute (Stateflow: the remaining parallel states are inactive)."""
    inst = _inst(GUARD)
    inst.step({"u": 0})
    r = inst.step_record({"u": 3})
    assert (r.state_after, r.fired, r.outputs["n"]) == ("Out", "E.P.R1.a -> Out [u == 3]", 0)


def test_parallel_siblings_run_after_a_transition_inside_a_child() -> None:
    """7.6: states above the transition's LCA continue: a transition inside R1 leaves R2 to
    execute in the same tick."""
    inst = _inst(GUARD)
    inst.step({"u": 0})
    r = inst.step_record({"u": 2})
    assert r.state_after == "E.P.R1.b | E.P.R2.x"
    assert r.outputs["n"] == 11


# ---------------------------------------------------------------- in() and counters
FAN = """\
chart: fan
sample_time: 1.0
decomposition: parallel
data:
  heat: {scope: output, type: bool}
states:
  Fan:
    order: FAN_ORDER
    default: Off
    states:
      Off:
        transitions:
          - to: On
            condition: after(1, sec)
      On:
        transitions:
          - to: Off
            condition: after(1, sec)
  Heater:
    order: HEATER_ORDER
    default: Off
    states:
      Off:
        entry: heat = False
        transitions:
          - to: On
            condition: in(Fan.On)
      On:
        entry: heat = True
        transitions:
          - to: Off
            condition: in(Fan.Off)
"""


def _fan(fan: int, heater: int) -> str:
    return FAN.replace("FAN_ORDER", str(fan)).replace("HEATER_ORDER", str(heater))


def test_in_sees_changes_made_earlier_in_the_tick() -> None:
    """C32 (IN, Fan and Heater): the heater, executing after the fan, follows it in the same
    tick; ordered first, it lags one tick."""
    inst = _inst(_fan(1, 2))
    recs = _run(inst, [{}] * 4)
    assert [r.state_after for r in recs] == ["Fan.Off | Heater.Off", "Fan.On | Heater.On",
                                             "Fan.Off | Heater.Off", "Fan.On | Heater.On"]
    assert recs[1].fired_all == ("Fan.Off -> Fan.On [after(1, sec)]",
                                 "Heater.Off -> Heater.On [in(Fan.On)]")
    lag = _inst(_fan(2, 1))
    recs = _run(lag, [{}] * 4)
    assert [r.state_after for r in recs] == ["Heater.Off | Fan.Off", "Heater.Off | Fan.On",
                                             "Heater.On | Fan.Off", "Heater.Off | Fan.On"]
    assert lag.active("Heater.Off") and lag.active("Fan") and not lag.active("Fan.Off")
    assert lag.regions() == {"Heater": "Off", "Fan": "On"}


def test_counters_per_state() -> None:
    """7.7 (TL: associated state, reset on reactivation): the superstate's counter runs on
    while its children change; a child's restarts at its entry."""
    text = """\
chart: counts
sample_time: 1.0
default: P
states:
  P:
    default: A
    transitions:
      - to: Q
        condition: after(3, tick)
    states:
      A:
        transitions:
          - to: B
            condition: after(1, tick)
      B:
        transitions:
          - to: A
            condition: after(1, tick)
  Q: {}
"""
    inst = _inst(text)
    slot = inst.compiled.slots
    recs = _run(inst, [{}] * 4)
    assert [r.state_after for r in recs] == ["P.A", "P.B", "P.A", "Q"]
    inst.reset()
    _run(inst, [{}] * 3)
    assert (inst.s[slot["P::__count"]], inst.s[slot["P.A::__count"]],
            inst.s[slot["P.B::__count"]]) == (2, 0, 1)


# ---------------------------------------------------------------- the API
def test_regions_active_and_errors_name_the_configuration() -> None:
    inst = _inst(NESTED)
    assert inst.regions() == {"": None, "P": None, "P.Q": None} and inst.state is None
    assert not inst.active("P")
    inst.step()
    assert inst.regions() == {"": "P", "P": "Q", "P.Q": "A"}
    assert inst.active("P") and inst.active("P.Q.A") and not inst.active("P.Q.B")
    assert not inst.active("Z")
    with pytest.raises(ParameterError, match=r"no state 'P\.Q\.C'; did you mean 'P\.Q\.B'"):
        inst.active("P.Q.C")
    assert inst.models_by_region["P.Q"].state == "A"
    assert [m.state for m in inst.models] == ["P", "Q", "A"]
    inst.step({"go": True})
    assert inst.regions() == {"": "Z", "P": None, "P.Q": None}
    assert [m.state for m in inst.models] == ["Z", INACTIVE, INACTIVE]

    text = NESTED.replace("  back: {scope: input, type: bool}\n",
                          "  back: {scope: input, type: bool}\n  z: {scope: local, type: int}\n")
    text = text.replace("B: {entry: pass}", "B: {entry: pass, during: z = 1 // z}")
    inst = _inst(text)
    inst.step()
    inst.step({"go": True})  # to Z
    inst.step({"go": False, "back": True})  # to P.Q.B
    with pytest.raises(ChartRuntimeError, match=r"chart 'nested', state P\.Q\.B, tick 3"):
        inst.step({"back": False})


def test_parallel_chart_has_no_top_level_machine() -> None:
    inst = _inst(_fan(1, 2))
    with pytest.raises(AttributeError):
        inst.machine  # noqa: B018 - the property raises
    assert len(inst.machines) == 2
    inst.step()
    assert inst.state == "Fan.Off | Heater.Off"
    inst.reset()
    assert inst.state is None and not inst.active("Fan")


def test_a_failed_first_tick_can_be_retried() -> None:
    """A run-time error in an entry action of the first tick leaves the chart not started: the
    next tick enters the default configuration again (states entered by the failed attempt are
    left first, without running their exit actions)."""
    text = """\
chart: fails
sample_time: 1.0
data:
  z: {scope: input, type: int}
  y: {scope: output, type: int}
default: P
states:
  P:
    default: A
    entry: y = 1
    exit: y = -1
    states:
      A:
        entry: y = 10 // z
"""
    inst = _inst(text)
    for _ in range(2):
        with pytest.raises(ChartRuntimeError, match=r"in P\.A\.entry, line 14; chart 'fails', "
                                                    r"default transition, tick 0"):
            inst.step()
        assert inst.state is None
    r = inst.step_record({"z": 2})
    assert (r.tick, r.state_after, r.fired, r.actions) == (0, "P.A", "default",
                                                           ("P.entry", "P.A.entry"))
    assert r.outputs["y"] == 5
