"""Conformance of both engines with Stateflow's documented semantics (issue #12).

One test per traced example of docs/design/hierarchy.md section 4 (C01, C02, C04-C15, C17-C34,
C36-C38; C03 and C16 were only partly retrieved and C35 is a load-time check in
tests/test_loader.py). Each docstring names the MathWorks page it reproduces (URLs from the design
page's section 2) and whether the example is *complete* (the page walks through every step),
*adapted* (a part needing something we do not have is dropped) or *rule* (a chart made for the
test that applies a rule the page states).

Every test runs on both engines (the ``engine`` fixture): the interpreted reference engine and the
batch engine with 3 lanes, every lane of which must reproduce the expected ticks; where the
example has a contrast, the last lane runs different inputs with its own expected ticks. A tick
is asserted in full: configuration before, the ordered action labels, the fired transition labels
and the configuration after (setup ticks that only lead to the situation of the page check the
configuration they reach).

Labels follow the contract of ``ncs_fsm/chart/model.py``: state actions ``P.A.entry``,
transition actions ``A->B.action`` / ``A->B.condition_action`` (inner ``P=>P.B.action``,
``P=>(history).action``), default actions ``P.default.action``; fired labels are
``TransitionDef.label`` (``A -> B E [c]``, ``P => P.B [c]``) and ``default`` at the first tick.
"""

from __future__ import annotations

import re

import pytest
from statechart_helpers import ENGINES, RESET, check, step

D = ("default",)
N: tuple[str, ...] = ()


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


def head(name: str, data: str = "", events: str = "") -> str:
    text = f"chart: {name}\nsample_time: 1.0\n"
    if events:
        text += f"events: [{events}]\n"
    if data:
        text += "data:\n" + "".join(f"  {line.strip()}\n" for line in data.strip().splitlines())
    return text


# --------------------------------------------------------------- 4.1 exclusive states
C01 = head("c01", "c: {scope: input, type: bool}", "E") + """\
default: S1
states:
  S1:
    entry: pass
    during: pass
    exit: pass
    transitions:
      - to: S2
        event: E
        condition: c
        condition_action: pass
        action: pass
  S2:
    entry: pass
"""


def test_c01_label_format_of_a_state_to_state_transition(engine: str) -> None:
    """C01, complete. XOR "Label Format for a State-to-State Transition":
    https://ww2.mathworks.cn/help/stateflow/ug/transitions-to-and-from-exclusive-or-states-examples.html
    Event and condition hold: condition action, exit source, transition action, enter target.
    Contrast: the condition is false, the transition is not taken and ``S1.during`` runs."""
    fire = ("S1->S2.condition_action", "S1.exit", "S1->S2.action", "S2.entry")
    check(engine, C01, [step(c=False), step("E", c=True)],
          [(None, ("S1.entry",), D, "S1"), ("S1", fire, ("S1 -> S2 E [c]",), "S2")],
          contrast=([step(c=False), step("E", c=False)],
                    [(None, ("S1.entry",), D, "S1"), ("S1", ("S1.during",), N, "S1")]))


C02 = head("c02", events="E_one") + """\
default: On
states:
  On:
    entry: pass
    exit: pass
    transitions:
      - to: Off
        event: E_one
        action: pass
  Off:
    entry: pass
    exit: pass
"""


def test_c02_exclusive_states_first_event(engine: str) -> None:
    """C02, adapted (the page's transition action broadcasts an event; ours is ``pass``).
    XOR "Process a First Event":
    https://ww2.mathworks.cn/help/stateflow/ug/transitions-to-and-from-exclusive-or-states-examples.html
    Contrast: without the event nothing runs."""
    check(engine, C02, [step(), step("E_one")],
          [(None, ("On.entry",), D, "On"),
           ("On", ("On.exit", "On->Off.action", "Off.entry"), ("On -> Off E_one",), "Off")],
          contrast=([step(), step()], [(None, ("On.entry",), D, "On"), ("On", N, N, "On")]))


C04 = head("c04", "C_one: {scope: input, type: bool}", "E_one") + """\
default: A
states:
  A:
    exit: pass
    transitions:
      - to: B
        event: E_one
        condition: C_one
        condition_action: pass
        action: pass
  B:
    entry: pass
"""


def test_c04_condition_action_and_transition_action(engine: str) -> None:
    """C04, complete. CA "Condition and Transition Action Behavior":
    https://uk.mathworks.com/help/stateflow/ug/condition-action-examples.html
    The condition action runs when the condition is found true, before the exit; the
    transition action between the exit and the entry. Contrast: a false condition runs
    neither."""
    check(engine, C04, [step(), step("E_one", C_one=True)],
          [(None, N, D, "A"),
           ("A", ("A->B.condition_action", "A.exit", "A->B.action", "B.entry"),
            ("A -> B E_one [C_one]",), "B")],
          contrast=([step(), step("E_one", C_one=False)], [(None, N, D, "A"), ("A", N, N, "A")]))


# ------------------------------------------------ 4.2 defaults, superstates, supertransitions
C05 = head("c05", events="E_one") + """\
default: A
states:
  A:
    entry: pass
    exit: pass
    transitions:
      - {to: B, event: E_one, action: pass}
  B:
    entry: pass
    default: B1
    states:
      B1:
        entry: pass
      B2:
        entry: pass
"""


def test_c05_default_transition_into_a_superstate(engine: str) -> None:
    """C05, complete. DEF "Default Transition in Exclusive (OR) Decomposition":
    https://uk.mathworks.com/help/stateflow/ug/default-transition-examples.html (R13:
    http://www.ece.northwestern.edu/IT/local-apps/matlabhelp/toolbox/stateflow/semant30.html)
    Entering a superstate runs its entry, then its default child's."""
    check(engine, C05, [step(), step("E_one")],
          [(None, ("A.entry",), D, "A"),
           ("A", ("A.exit", "A->B.action", "B.entry", "B.B1.entry"), ("A -> B E_one",), "B.B1")])


C06 = head("c06", "c: {scope: input, type: bool}") + """\
default: B
states:
  B:
    entry: pass
    during: pass
    default: B1
    states:
      B1:
        entry: pass
        during: pass
        exit: pass
        transitions:
          - {to: B2, condition: c}
      B2:
        entry: pass
"""


def test_c06_a_superstate_and_its_child_both_execute(engine: str) -> None:
    """C06, adapted (the junction matters only at entry). DEF "Default Transition to a
    Junction": https://uk.mathworks.com/help/stateflow/ug/default-transition-examples.html
    B checks its transitions, runs its during action, then B1 does the same. Contrast: B1's
    transition holds: B's during still runs first."""
    start = (None, ("B.entry", "B.B1.entry"), D, "B.B1")
    check(engine, C06, [step(c=False), step()],
          [start, ("B.B1", ("B.during", "B.B1.during"), N, "B.B1")],
          contrast=([step(c=False), step(c=True)],
                    [start, ("B.B1", ("B.during", "B.B1.exit", "B.B2.entry"),
                             ("B.B1 -> B.B2 [c]",), "B.B2")]))


C07 = head("c07", """
    c1: {scope: input, type: bool}
    c2: {scope: input, type: bool}
    n: {scope: output, type: int}
""") + """\
functions:
  probe:
    outputs: {r: bool}
    body: |
      n += 1
      r = True
default: Normal
states:
  Normal:
    exit: pass
    default: Unplugged
    transitions:
      - {to: Fault, condition: c1, action: pass}
    states:
      Unplugged:
        exit: pass
        transitions:
          - {to: Plugged, condition: probe() and c2}
      Plugged:
        entry: pass
  Fault:
    entry: pass
"""


def test_c07_parent_outer_transitions_win_over_the_childs(engine: str) -> None:
    """C07, rule. The superstate's outer transitions are tested before its children's:
    EXE https://mathworks.com/help/stateflow/ug/chart-during-actions.html (workflow), MATLAB
    Answers https://uk.mathworks.com/matlabcentral/answers/2138501-stateflow-how-to-add-a-preemptive-transition-no-depth-first-semantic
    and https://uk.mathworks.com/matlabcentral/answers/8150-stateflow-question-transitions-evaluated-before-state-is-executed
    The child's condition is not even evaluated (its call counter stays 0). Contrast: with
    ``c1`` false the child's transition is tested (counter 1) and fires."""
    runs = check(engine, C07, [step(c1=False, c2=False), step(c1=True, c2=True)],
                 [(None, N, D, "Normal.Unplugged"),
                  ("Normal.Unplugged",
                   ("Normal.Unplugged.exit", "Normal.exit", "Normal->Fault.action", "Fault.entry"),
                   ("Normal -> Fault [c1]",), "Fault")],
                 contrast=([step(c1=False, c2=False), step(c1=False, c2=True)],
                           [(None, N, D, "Normal.Unplugged"),
                            ("Normal.Unplugged",
                             ("Normal.Unplugged.exit", "Normal.Plugged.entry"),
                             ("Normal.Unplugged -> Normal.Plugged [probe() and c2]",),
                             "Normal.Plugged")]))
    assert runs[0][1].outputs["n"] == 0  # the first tick tests nothing either
    assert runs[-1][1].outputs["n"] == 1


C08 = head("c08") + """\
default: P
states:
  P:
    entry: pass
    during: pass
    default: A
    states:
      A:
        entry: pass
        during: pass
      B:
        entry: pass
"""


def test_c08_first_tick_only_enters_the_default_configuration(engine: str) -> None:
    """C08, rule. ENT "Chart Entry":
    https://uk.mathworks.com/help/stateflow/ug/chart-initialization-and-entry-actions.html and
    TCE https://uk.mathworks.com/help/stateflow/ug/types-of-chart-execution.html: the first
    wake-up enters the default configuration top-down and runs no during action."""
    check(engine, C08, [step(), step()],
          [(None, ("P.entry", "P.A.entry"), D, "P.A"),
           ("P.A", ("P.during", "P.A.during"), N, "P.A")])


def two_superstates(name: str, extra_a: str, extra_a2: str) -> str:
    return head(name, "z: {scope: output, type: int}\n go: {scope: input, type: bool}") + f"""\
default: StateA
states:
  StateA:
    entry: pass
    exit: z += 1
    default: StateA1
{extra_a}    states:
      StateA1:
        entry: pass
        exit: pass
        transitions:
          - {{to: StateA2, condition: go}}
      StateA2:
        entry: pass
        exit: pass
{extra_a2}  StateB:
    entry: pass
    exit: pass
    default: StateB1
    states:
      StateB1:
        entry: pass
        exit: pass
      StateB2:
        entry: pass
        exit: pass
"""


C09 = two_superstates("c09", "    transitions:\n      - {to: StateB, action: pass}\n", "")


def test_c09_exit_a_state(engine: str) -> None:
    """C09, adapted (the page's data values are in a figure). EXT "Exit a State Example":
    https://mathworks.com/help/stateflow/ug/chart-exit-actions.html
    The active child exits first, then the state (its exit action sets ``z``), then the
    transition action, then the entry of the destination through its default."""
    runs = check(engine, C09, [step(go=False), step()],
                 [(None, ("StateA.entry", "StateA.StateA1.entry"), D, "StateA.StateA1"),
                  ("StateA.StateA1",
                   ("StateA.StateA1.exit", "StateA.exit", "StateA->StateB.action",
                    "StateB.entry", "StateB.StateB1.entry"),
                   ("StateA -> StateB",), "StateB.StateB1")])
    assert [t.outputs["z"] for t in runs[0]] == [0, 1]


C10 = two_superstates("c10", "", "        transitions:\n"
                      "          - {to: StateB.StateB1, action: pass}\n")


def test_c10_exit_through_a_supertransition(engine: str) -> None:
    """C10, complete as to order. EXT "Exit a State by Using a Supertransition":
    https://mathworks.com/help/stateflow/ug/chart-exit-actions.html; SUP
    https://uk.mathworks.com/help/stateflow/ug/moving-between-different-levels-of-hierarchy-with-supertransitions.html
    The source exits, then its parent; the destination's parent is entered, then the target."""
    runs = check(engine, C10, [step(go=False), step(go=True), step(go=False)],
                 ["StateA.StateA1",
                  ("StateA.StateA1", ("StateA.StateA1.exit", "StateA.StateA2.entry"),
                   ("StateA.StateA1 -> StateA.StateA2 [go]",), "StateA.StateA2"),
                  ("StateA.StateA2",
                   ("StateA.StateA2.exit", "StateA.exit", "StateA.StateA2->StateB.StateB1.action",
                    "StateB.entry", "StateB.StateB1.entry"),
                   ("StateA.StateA2 -> StateB.StateB1",), "StateB.StateB1")])
    assert [t.outputs["z"] for t in runs[0]] == [0, 0, 1]


C11 = head("c11", "go: {scope: input, type: bool}") + """\
default: A
states:
  A:
    entry: pass
    exit: pass
    default: A1
    states:
      A1:
        entry: pass
        exit: pass
        transitions:
          - {to: B.B2, condition: go, action: pass}
  B:
    entry: pass
    default: {to: B1, action: pass}
    states:
      B1:
        entry: pass
      B2:
        entry: pass
        default: {to: B2a, action: pass}
        states:
          B2a:
            entry: pass
          B2b:
            entry: pass
"""


def test_c11_supertransition_into_a_nested_superstate(engine: str) -> None:
    """C11, rule. SUP (first figure, between substates of sibling states):
    https://uk.mathworks.com/help/stateflow/ug/moving-between-different-levels-of-hierarchy-with-supertransitions.html;
    PEE "Steps for Entering a State":
    http://fr.mathworks.com/help/stateflow/ug/process-for-entering-executing-and-exiting-states.html?nocookie=true
    The path B, B.B2 is entered (B's default is bypassed), then B2 through its default
    transition (its action before its child's entry)."""
    check(engine, C11, [step(go=False), step(go=True)],
          [(None, ("A.entry", "A.A1.entry"), D, "A.A1"),
           ("A.A1", ("A.A1.exit", "A.exit", "A.A1->B.B2.action", "B.entry", "B.B2.entry",
                     "B.B2.default.action", "B.B2.B2a.entry"),
            ("A.A1 -> B.B2 [go]",), "B.B2.B2a")])


C12 = head("c12", "go: {scope: input, type: bool}\n c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    entry: pass
    exit: pass
    default: A
    transitions:
      - {to: P, condition: c, action: pass}
    states:
      A:
        entry: pass
        exit: pass
        transitions:
          - {to: B, condition: go}
      B:
        entry: pass
        exit: pass
"""


def test_c12_self_loop_on_a_superstate_leaves_and_reenters_it(engine: str) -> None:
    """C12, rule. CTR "Self-Loop Transitions":
    https://in.mathworks.com/help/stateflow/ug/create-transitions-between-states.html; GRP
    step 5.2 https://uk.mathworks.com/help/stateflow/ug/process-for-grouping-and-executing-transitions.html
    (the immediate children of the transition's parent exit)."""
    check(engine, C12, [step(go=False, c=False), step(go=True), step(go=False, c=True)],
          [(None, ("P.entry", "P.A.entry"), D, "P.A"),
           ("P.A", ("P.A.exit", "P.B.entry"), ("P.A -> P.B [go]",), "P.B"),
           ("P.B", ("P.B.exit", "P.exit", "P->P.action", "P.entry", "P.A.entry"),
            ("P -> P [c]",), "P.A")])


C13 = head("c13", "go: {scope: input, type: bool}\n c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    entry: pass
    exit: pass
    default: A
    states:
      A:
        entry: pass
        transitions:
          - {to: B, condition: go}
      B:
        exit: pass
        transitions:
          - {to: P, condition: c, action: pass}
"""


def test_c13_transition_from_a_child_to_its_own_parent(engine: str) -> None:
    """C13, rule (the design's LCA choice, section 7.4; the rule R4 from XOR
    https://ww2.mathworks.cn/help/stateflow/ug/transitions-to-and-from-exclusive-or-states-examples.html
    and GRP https://uk.mathworks.com/help/stateflow/ug/process-for-grouping-and-executing-transitions.html):
    ``P.B -> P`` exits P and re-enters it through its default."""
    check(engine, C13, [step(go=False, c=False), step(go=True), step(go=False, c=True)],
          ["P.A", ("P.A", N, ("P.A -> P.B [go]",), "P.B"),
           ("P.B", ("P.B.exit", "P.exit", "P.B->P.action", "P.entry", "P.A.entry"),
            ("P.B -> P [c]",), "P.A")])


# ------------------------------------------------------------------ 4.3 inner transitions
C14 = head("c14", "C_one: {scope: input, type: bool}", "E_one") + """\
default: A
states:
  A:
    entry: pass
    during: pass
    exit: pass
    transitions:
      - {to: B, event: E_one, condition: C_one, action: pass}
    inner:
      - {to: A, event: E_one, action: pass}
  B:
    entry: pass
"""
INNER_SELF = ("A", ("A.during", "A=>A.action"), ("A => A E_one",), "A")
OUTER_AB = ("A", ("A.exit", "A->B.action", "B.entry"), ("A -> B E_one [C_one]",), "B")


def test_c14_inner_transition_first_event(engine: str) -> None:
    """C14, complete. INX "Process One Event":
    https://uk.mathworks.com/help/stateflow/ug/inner-transition-examples.html (R13:
    http://www.ece.northwestern.edu/CFS/local-apps/matlabhelp/toolbox/stateflow/semant33.html)
    The outer transition is invalid; A's during runs, then the inner self-loop's action; A is
    neither exited nor entered. Contrast: with ``C_one`` true the outer transition wins (C15)."""
    check(engine, C14, [step(C_one=False), step("E_one")],
          [(None, ("A.entry",), D, "A"), INNER_SELF],
          contrast=([step(C_one=False), step("E_one", C_one=True)],
                    [(None, ("A.entry",), D, "A"), OUTER_AB]))


def test_c15_inner_transition_second_event(engine: str) -> None:
    """C15, complete. INX "Process a Second Event":
    https://uk.mathworks.com/help/stateflow/ug/inner-transition-examples.html
    After the first event (C14), ``C_one`` holds: the outer transition fires."""
    check(engine, C14, [step(C_one=False), step("E_one"), step("E_one", C_one=True)],
          [(None, ("A.entry",), D, "A"), INNER_SELF, OUTER_AB])


C17 = head("c17", "C_one: {scope: input, type: bool}\n C_two: {scope: input, type: bool}",
           "E_one") + """\
default: A
states:
  A:
    entry: pass
    during: pass
    default: A1
    inner:
      - {to: A1, event: E_one, condition: C_one, action: pass}
      - {to: A2, event: E_one, condition: C_two, action: pass}
      - {to: A3, event: E_one, action: pass}
    states:
      A1:
        entry: pass
        exit: pass
      A2:
        entry: pass
        exit: pass
      A3:
        entry: pass
        exit: pass
"""
C17_START = (None, ("A.entry", "A.A1.entry"), D, "A.A1")
TO_A2 = ("A.A1", ("A.during", "A.A1.exit", "A=>A.A2.action", "A.A2.entry"),
         ("A => A.A2 E_one [C_two]",), "A.A2")


def test_c17_inner_transition_to_a_connective_junction(engine: str) -> None:
    """C17, adapted (the junction's three branches are three ordered inner transitions).
    INX "Inner Transition to a Connective Junction":
    https://uk.mathworks.com/help/stateflow/ug/inner-transition-examples.html (R13:
    http://www.ece.northwestern.edu/CFS/local-apps/matlabhelp/toolbox/stateflow/semant34.html)
    Contrast: no condition holds, the unlabelled branch to A3 is taken."""
    check(engine, C17, [step(C_one=False, C_two=True), step("E_one")], [C17_START, TO_A2],
          contrast=([step(C_one=False, C_two=False), step("E_one")],
                    [C17_START, ("A.A1", ("A.during", "A.A1.exit", "A=>A.A3.action",
                                          "A.A3.entry"), ("A => A.A3 E_one",), "A.A3")]))


def test_c18_inner_transition_to_the_active_child_reenters_it(engine: str) -> None:
    """C18, rule-complete. INN note under "Inner Transition to a Connective Junction":
    https://mathworks.com/help/stateflow/ug/inner-transitions.html; INX second event with the
    junction: https://uk.mathworks.com/help/stateflow/ug/inner-transition-examples.html
    A.A2 is active and its branch is valid: it exits and re-enters; A is neither."""
    check(engine, C17, [step(C_one=False, C_two=True), step("E_one"), step("E_one")],
          [C17_START, TO_A2,
           ("A.A2", ("A.during", "A.A2.exit", "A=>A.A2.action", "A.A2.entry"),
            ("A => A.A2 E_one [C_two]",), "A.A2")])


C19 = head("c19", "go: {scope: input, type: bool}\n c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    entry: pass
    during: pass
    exit: pass
    history: shallow
    default: X
    inner:
      - {to_history: true, condition: c, action: pass}
    states:
      X:
        entry: pass
        exit: pass
        transitions:
          - {to: Y, condition: go}
      Y:
        entry: pass
        exit: pass
"""


def test_c19_inner_transition_to_a_history_junction(engine: str) -> None:
    """C19, rule. HJ "Tip":
    https://uk.mathworks.com/help/stateflow/ug/recording-state-activity-with-history-junctions.html;
    HJ20 "History Junctions and Inner Transitions":
    https://cs400-web.cs.wisc.edu/nchou/s/matlab-2020b/amd64_rhel7/help/stateflow/ug/history-junctions.html
    The active child exits and is re-entered; P is neither exited nor entered."""
    check(engine, C19, [step(go=False, c=False), step(go=True), step(go=False, c=True)],
          [(None, ("P.entry", "P.X.entry"), D, "P.X"),
           ("P.X", ("P.during", "P.X.exit", "P.Y.entry"), ("P.X -> P.Y [go]",), "P.Y"),
           ("P.Y", ("P.during", "P.Y.exit", "P=>(history).action", "P.Y.entry"),
            ("P => (history) [c]",), "P.Y")])


C20 = head("c20", "c: {scope: input, type: bool}") + """\
default: A
states:
  A:
    during: pass
    on:
      - when: every(1, tick)
        do: pass
    default: A1
    states:
      A1:
        during: pass
        transitions:
          - {to: A2, condition: c}
      A2:
        entry: pass
"""


def test_c20_superstate_actions_run_before_the_child(engine: str) -> None:
    """C20, adapted (``on E_three`` becomes an ``on`` action at every tick). SUPA:
    https://uk.mathworks.com/help/stateflow/ug/event-actions-in-a-superstate-example.html
    A's during and on actions run, then A checks its child, which runs its during."""
    check(engine, C20, [step(c=False), step(), step()],
          [(None, N, D, "A.A1"),
           ("A.A1", ("A.during", "A.on[0]", "A.A1.during"), N, "A.A1"),
           ("A.A1", ("A.during", "A.on[0]", "A.A1.during"), N, "A.A1")])


C21 = head("c21", """
    c1: {scope: input, type: bool}
    c2: {scope: input, type: bool}
    c3: {scope: input, type: bool}
""") + """\
default: P
states:
  P:
    during: pass
    exit: pass
    default: A
    transitions:
      - {to: Q, condition: c1, action: pass}
    inner:
      - {to: B, condition: c2, action: pass}
    states:
      A:
        during: pass
        exit: pass
        transitions:
          - {to: B, condition: c3, action: pass}
      B:
        entry: pass
  Q:
    entry: pass
"""


def test_c21_outer_during_inner_children_in_one_state(engine: str) -> None:
    """C21, rule. EXE https://mathworks.com/help/stateflow/ug/chart-during-actions.html
    ("Outer Transition", "During Actions", "Inner Transitions") and R13-EXE
    http://www.ece.northwestern.edu/local-apps/matlabhelp/toolbox/stateflow/semant12.html
    (four steps). The inner transition fires, so the child does not execute. Contrasts: the
    outer transition wins over both; with the inner one false, the child's transition fires."""
    off = step(c1=False, c2=False, c3=False)
    start = (None, N, D, "P.A")
    lanes_main = [off, step(c2=True, c3=True)]
    want_main = [start, ("P.A", ("P.during", "P.A.exit", "P=>P.B.action", "P.B.entry"),
                         ("P => P.B [c2]",), "P.B")]
    outer = ([off, step(c1=True, c2=True, c3=True)],
             [start, ("P.A", ("P.A.exit", "P.exit", "P->Q.action", "Q.entry"),
                      ("P -> Q [c1]",), "Q")])
    child = ([off, step(c3=True)],
             [start, ("P.A", ("P.during", "P.A.exit", "P.A->P.B.action", "P.B.entry"),
                      ("P.A -> P.B [c3]",), "P.B")])
    check(engine, C21, lanes_main, want_main, contrast=outer)
    check(engine, C21, lanes_main, want_main, contrast=child)


# --------------------------------------------------------------------------- 4.4 history
C22 = head("c22", "go: {scope: input, type: bool}\n back: {scope: input, type: bool}",
           "E_one") + """\
default: A
states:
  A:
    entry: pass
    exit: pass
    transitions:
      - {to: B, event: E_one}
  B:
    entry: pass
    history: shallow
    default: B1
    transitions:
      - {to: A, condition: back}
    states:
      B1:
        entry: pass
        transitions: [{to: B2, condition: go}]
      B2:
        entry: pass
        transitions: [{to: B3, condition: go}]
      B3:
        entry: pass
        transitions: [{to: B4, condition: go}]
      B4:
        entry: pass
"""


def test_c22_default_transition_and_a_history_junction(engine: str) -> None:
    """C22, complete. DEF "Default Transition and a History Junction":
    https://uk.mathworks.com/help/stateflow/ug/default-transition-examples.html (R13:
    http://www.ece.northwestern.edu/IT/local-apps/matlabhelp/toolbox/stateflow/semant30.html)
    The first entry of B uses its default; after leaving from B4, B is re-entered at B4."""
    check(engine, C22,
          [step(go=False, back=False), step("E_one"), step(go=True), step(), step(),
           step(go=False, back=True), step("E_one", back=False)],
          [(None, ("A.entry",), D, "A"),
           ("A", ("A.exit", "B.entry", "B.B1.entry"), ("A -> B E_one",), "B.B1"),
           "B.B2", "B.B3", "B.B4",
           ("B.B4", ("A.entry",), ("B -> A [back]",), "A"),
           ("A", ("A.exit", "B.entry", "B.B4.entry"), ("A -> B E_one",), "B.B4")])


POWER = head("power", "up: {scope: input, type: bool}", "switch_on, switch_off") + """\
default: Power_off
states:
  Power_off:
    entry: pass
    exit: pass
    transitions:
      - {to: Power_on, event: switch_on}
  Power_on:
    entry: pass
    history: shallow
    default: Low
    transitions:
      - {to: Power_off, event: switch_off}
    states:
      Low:
        entry: pass
        transitions:
          - {to: High, condition: up}
      High:
        entry: pass
"""
ON_LOW = ("Power_off", ("Power_off.exit", "Power_on.entry", "Power_on.Low.entry"),
          ("Power_off -> Power_on switch_on",), "Power_on.Low")
POWER_SCENARIO = [step(up=False), step("switch_on"), step(up=True),
                  step("switch_off", up=False), step("switch_on")]
POWER_WANT = [
    (None, ("Power_off.entry",), D, "Power_off"), ON_LOW,
    ("Power_on.Low", ("Power_on.High.entry",), ("Power_on.Low -> Power_on.High [up]",),
     "Power_on.High"),
    ("Power_on.High", ("Power_off.entry",), ("Power_on -> Power_off switch_off",), "Power_off"),
    ("Power_off", ("Power_off.exit", "Power_on.entry", "Power_on.High.entry"),
     ("Power_off -> Power_on switch_on",), "Power_on.High")]


def test_c23_history_junction_power_on_power_off(engine: str) -> None:
    """C23, complete scenario. HJ20 "Example of History Junctions":
    https://cs400-web.cs.wisc.edu/nchou/s/matlab-2020b/amd64_rhel7/help/stateflow/ug/history-junctions.html
    Switching on again returns to the substate that was active when switched off."""
    check(engine, POWER, POWER_SCENARIO, POWER_WANT)


LAMP = head("lamp", "power: {scope: input, type: bool}\n blink: {scope: input, type: bool}") + """\
default: Off
states:
  Off:
    entry: pass
    transitions:
      - {to: On, condition: power}
  On:
    entry: pass
    exit: pass
    history: shallow
    default: Solid
    transitions:
      - {to: Off, condition: not power}
    states:
      Solid:
        entry: pass
        exit: pass
        transitions:
          - {to: Blinking, condition: blink}
      Blinking:
        entry: pass
        exit: pass
"""


def test_c24_lamp_with_history(engine: str) -> None:
    """C24, complete scenario. HJ:
    https://uk.mathworks.com/help/stateflow/ug/recording-state-activity-with-history-junctions.html
    The first entry of On goes to Solid; after Blinking, Off and On again return to Blinking."""
    check(engine, LAMP,
          [step(power=False, blink=False), step(power=True), step(blink=True),
           step(power=False), step(power=True)],
          [(None, ("Off.entry",), D, "Off"),
           ("Off", ("On.entry", "On.Solid.entry"), ("Off -> On [power]",), "On.Solid"),
           ("On.Solid", ("On.Solid.exit", "On.Blinking.entry"),
            ("On.Solid -> On.Blinking [blink]",), "On.Blinking"),
           ("On.Blinking", ("On.Blinking.exit", "On.exit", "Off.entry"),
            ("On -> Off [not power]",), "Off"),
           ("Off", ("On.entry", "On.Blinking.entry"), ("Off -> On [power]",), "On.Blinking")])


def test_c25_history_memory_starts_at_chart_initialisation(engine: str) -> None:
    """C25, rule. R13-ENT step 5.2 (history is used only if a child has been active since the
    chart was last initialised):
    http://www.ece.northwestern.edu/local-apps/matlabhelp/toolbox/stateflow/semant11.html
    After ``reset()`` the first ``switch_on`` enters ``Power_on.Low`` again."""
    check(engine, POWER, [*POWER_SCENARIO, RESET, step(), step("switch_on")],
          [*POWER_WANT, (None, ("Power_off.entry",), D, "Power_off"), ON_LOW])


# --------------------------------------------------------------------------- 4.5 parallel
C26 = head("c26", "go: {scope: input, type: bool}") + """\
default: X
states:
  X:
    exit: pass
    transitions:
      - {to: P.D, condition: go, action: pass}
  P:
    entry: pass
    decomposition: parallel
    states:
      A: {order: 1, entry: pass}
      B: {order: 2, entry: pass}
      C: {order: 4, entry: pass}
      D: {order: 3, entry: pass}
"""


def test_c26_entering_one_parallel_child_enters_all_in_order(engine: str) -> None:
    """C26, complete. R14-ENT example (A, B, D, C with order numbers 1-4):
    https://globec.whoi.edu/data/matlabr14sp2/help/toolbox/stateflow/help.jar:semantics13.html;
    R13-ENT steps 2 and 6 http://www.ece.northwestern.edu/local-apps/matlabhelp/toolbox/stateflow/semant11.html;
    PEE step 2. A transition to P.D enters every child of P in execution order."""
    check(engine, C26, [step(go=False), step(go=True)],
          [(None, N, D, "X"),
           ("X", ("X.exit", "X->P.D.action", "P.entry", "P.A.entry", "P.B.entry", "P.D.entry",
                  "P.C.entry"), ("X -> P.D [go]",), "P.A | P.B | P.D | P.C")])


C27 = head("c27") + """\
decomposition: parallel
states:
  R1:
    entry: pass
    during: pass
    default: x
    states:
      x: {entry: pass, during: pass}
  R2:
    entry: pass
    during: pass
    default: y
    states:
      y: {entry: pass, during: pass}
"""


def test_c27_top_level_parallel_states_activate_in_order(engine: str) -> None:
    """C27, complete. ENT "Chart Entry":
    https://uk.mathworks.com/help/stateflow/ug/chart-initialization-and-entry-actions.html;
    TCE https://uk.mathworks.com/help/stateflow/ug/types-of-chart-execution.html
    Entry is depth-first per region, regions in order; then each executes in order."""
    check(engine, C27, [step(), step()],
          [(None, ("R1.entry", "R1.x.entry", "R2.entry", "R2.y.entry"), D, "R1.x | R2.y"),
           ("R1.x | R2.y", ("R1.during", "R1.x.during", "R2.during", "R2.y.during"), N,
            "R1.x | R2.y")])


def c28_chart(order1: int, order2: int) -> str:
    return head("c28", "f: {scope: local, type: bool}") + f"""\
default: A
states:
  A:
    during: pass
    decomposition: parallel
    states:
      A1:
        order: {order1}
        during: f = True
        default: A1a
        states:
          A1a: {{during: pass}}
          A1b: {{during: pass}}
      A2:
        order: {order2}
        during: pass
        default: A2a
        states:
          A2a:
            exit: pass
            transitions:
              - {{to: A2b, condition: f, action: pass}}
          A2b:
            entry: pass
"""


def test_c28_parallel_children_execute_in_order_parent_first(engine: str) -> None:
    """C28, adapted (PAR's nested broadcast is dropped). PORD "Control Execution Order in
    Nested States" and "Impact on Chart Behavior":
    https://uk.mathworks.com/help/stateflow/ug/control-state-execution-order.html; PAR
    https://uk.mathworks.com/help/stateflow/ug/parallel-and-state-examples.html; PIMP
    https://ww2.mathworks.cn/help/stateflow/ug/utilize-parallel-state-execution.html
    A1 sets ``f`` in its during action, A2 reads it in the same tick. Contrast (orders swapped):
    A2 runs before ``f`` is set and its transition fires one tick later."""
    fire = ("A.A2.A2a.exit", "A.A2.A2a->A.A2.A2b.action", "A.A2.A2b.entry")
    fired = ("A.A2.A2a -> A.A2.A2b [f]",)
    check(engine, c28_chart(1, 2), [step(), step()],
          [(None, N, D, "A.A1.A1a | A.A2.A2a"),
           ("A.A1.A1a | A.A2.A2a",
            ("A.during", "A.A1.during", "A.A1.A1a.during", "A.A2.during", *fire), fired,
            "A.A1.A1a | A.A2.A2b")])
    check(engine, c28_chart(2, 1), [step(), step(), step()],
          [(None, N, D, "A.A2.A2a | A.A1.A1a"),
           ("A.A2.A2a | A.A1.A1a", ("A.during", "A.A2.during", "A.A1.during", "A.A1.A1a.during"),
            N, "A.A2.A2a | A.A1.A1a"),
           ("A.A2.A2a | A.A1.A1a",
            ("A.during", "A.A2.during", *fire, "A.A1.during", "A.A1.A1a.during"), fired,
            "A.A2.A2b | A.A1.A1a")])


C29 = head("c29") + """\
decomposition: parallel
states:
  a:
    order: 1
    entry: pass
    during: pass
    decomposition: parallel
    states:
      d: {order: 1, entry: pass, during: pass}
      f: {order: 2, entry: pass, during: pass}
  b: {order: 3, entry: pass, during: pass}
  c: {order: 2, entry: pass, during: pass}
  g: {order: 4, entry: pass, during: pass}
"""


def test_c29_order_maintenance_example(engine: str) -> None:
    """C29, complete as to the resulting numbers. PEXO "Order Maintenance for Parallel States":
    https://it.mathworks.com/help/stateflow/ug/execution-order-for-parallel-states.html
    Execution (and entry) follows the order numbers, at every level: a (d, f), c, b, g."""
    config = "a.d | a.f | c | b | g"
    check(engine, C29, [step(), step()],
          [(None, ("a.entry", "a.d.entry", "a.f.entry", "c.entry", "b.entry", "g.entry"), D,
            config),
           (config, ("a.during", "a.d.during", "a.f.during", "c.during", "b.during", "g.during"),
            N, config)])


C30 = head("c30", "c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    exit: pass
    decomposition: parallel
    states:
      R1:
        exit: pass
        default: x
        states:
          x:
            exit: pass
            transitions:
              - {to: Q, condition: c, action: pass}
      R2:
        exit: pass
        default: y
        states:
          y: {exit: pass}
      R3:
        exit: pass
        default: z
        states:
          z: {exit: pass}
  Q:
    entry: pass
"""


def test_c30_exiting_a_parallel_state_exits_children_in_reverse(engine: str) -> None:
    """C30, rule (pins the reading of R7). R13-EXT steps 1-2:
    http://www.ece.northwestern.edu/local-apps/matlabhelp/toolbox/stateflow/semant13.html;
    EXT https://mathworks.com/help/stateflow/ug/chart-exit-actions.html
    Regions exit last entered first, each after its active child, then P."""
    check(engine, C30, [step(c=False), step(c=True)],
          [(None, N, D, "P.R1.x | P.R2.y | P.R3.z"),
           ("P.R1.x | P.R2.y | P.R3.z",
            ("P.R3.z.exit", "P.R3.exit", "P.R2.y.exit", "P.R2.exit", "P.R1.x.exit", "P.R1.exit",
             "P.exit", "P.R1.x->Q.action", "Q.entry"), ("P.R1.x -> Q [c]",), "Q")])


def air(during: str, exits: bool) -> str:
    ex = "exit: pass" if exits else ""
    return head("air", """
        power: {scope: input, type: bool}
        temp: {scope: input, type: double}
        airflow: {scope: output, type: int}
    """) + f"""\
default: PowerOff
states:
  PowerOff:
    entry: pass
    {ex}
    transitions:
      - {{to: PowerOn, condition: power}}
  PowerOn:
    {ex}
    decomposition: parallel
    transitions:
      - {{to: PowerOff, condition: not power, action: pass}}
    states:
      FAN1:
        order: 1
        {ex}
        default: Off
        states:
          Off:
            {ex}
            transitions: [{{to: On, condition: temp >= 120}}]
          On:
            {ex}
            transitions: [{{to: Off, condition: temp < 120}}]
      FAN2:
        order: 2
        {ex}
        default: Off
        states:
          Off:
            {ex}
            transitions: [{{to: On, condition: temp >= 150}}]
          On:
            {ex}
            transitions: [{{to: Off, condition: temp < 150}}]
      SpeedValue:
        order: 3
        {ex}
        {during}
"""


def test_c31_air_controller_outer_transition_of_a_parallel_superstate(engine: str) -> None:
    """C31, complete as to structure. AIR:
    https://jp.mathworks.com/help/stateflow/ug/model-air-temperature-controler.html,
    https://www.mathworks.com/help//releases/R2021a/stateflow/ug/the-stateflow-chart.html
    Switching off exits the three regions in reverse order, each after its active child."""
    on = "PowerOn.FAN1.Off | PowerOn.FAN2.Off | PowerOn.SpeedValue"
    on1 = "PowerOn.FAN1.On | PowerOn.FAN2.Off | PowerOn.SpeedValue"
    check(engine, air("", True),
          [step(power=False, temp=100.0), step(power=True), step(temp=130.0), step(power=False)],
          [(None, ("PowerOff.entry",), D, "PowerOff"),
           ("PowerOff", ("PowerOff.exit",), ("PowerOff -> PowerOn [power]",), on),
           (on, ("PowerOn.FAN1.Off.exit",), ("PowerOn.FAN1.Off -> PowerOn.FAN1.On [temp >= 120]",),
            on1),
           (on1, ("PowerOn.SpeedValue.exit", "PowerOn.FAN2.Off.exit", "PowerOn.FAN2.exit",
                  "PowerOn.FAN1.On.exit", "PowerOn.FAN1.exit", "PowerOn.exit",
                  "PowerOn->PowerOff.action", "PowerOff.entry"),
            ("PowerOn -> PowerOff [not power]",), "PowerOff")])


# ---------------------------------------------------------------------------------- 4.6 in()
def fan_heater(fan: int, heater: int) -> str:
    return head("fan_heater") + f"""\
decomposition: parallel
states:
  Fan:
    order: {fan}
    default: Off
    states:
      Off:
        transitions: [{{to: On, condition: "after(1, sec)"}}]
      On:
        transitions: [{{to: Off, condition: "after(1, sec)"}}]
  Heater:
    order: {heater}
    default: Off
    states:
      Off:
        transitions: [{{to: On, condition: in(Fan.On)}}]
      On:
        transitions: [{{to: Off, condition: in(Fan.Off)}}]
"""


FAN_ON = "Fan.Off -> Fan.On [after(1, sec)]"
FAN_OFF = "Fan.On -> Fan.Off [after(1, sec)]"
HEAT_ON = "Heater.Off -> Heater.On [in(Fan.On)]"
HEAT_OFF = "Heater.On -> Heater.Off [in(Fan.Off)]"


def test_c32_fan_and_heater(engine: str) -> None:
    """C32, complete. IN "Check State Activity by Using the in Operator":
    https://uk.mathworks.com/help/stateflow/ug/checking-state-activity.html; INR
    https://uk.mathworks.com/help/stateflow/ref/in.html (first example)
    Heater executes after Fan and sees its new state in the same tick. Contrast (Heater
    ordered first): it lags one tick."""
    off, on = "Fan.Off | Heater.Off", "Fan.On | Heater.On"
    check(engine, fan_heater(1, 2), [step()] * 4,
          [(None, N, D, off), (off, N, (FAN_ON, HEAT_ON), on), (on, N, (FAN_OFF, HEAT_OFF), off),
           (off, N, (FAN_ON, HEAT_ON), on)])
    s0, s1, s2 = "Heater.Off | Fan.Off", "Heater.Off | Fan.On", "Heater.On | Fan.Off"
    check(engine, fan_heater(2, 1), [step()] * 4,
          [(None, N, D, s0), (s0, N, (FAN_ON,), s1), (s1, N, (HEAT_ON, FAN_OFF), s2),
           (s2, N, (HEAT_OFF, FAN_ON), s1)])


C33 = head("c33", "u: {scope: input, type: double}") + """\
decomposition: parallel
states:
  Place:
    order: 1
    default: L
    states:
      L:
        transitions: [{to: R, condition: u > 0}]
      R:
        transitions: [{to: L, condition: u < 0}]
  Tracker:
    order: 2
    default: Moved_Left
    states:
      Moved_Left:
        transitions: [{to: Moved_Right, condition: in(Place.R)}]
      Moved_Right:
        transitions: [{to: Moved_Left, condition: in(Place.L)}]
"""


def test_c33_place_and_tracker(engine: str) -> None:
    """C33, complete. IN (older version with the Place/Tracker example):
    http://www.mathworks.com/help/stateflow/ug/checking-state-activity.html?nocookie=true
    The tick where ``u`` becomes positive fires both Place and Tracker; negative, both back.
    Contrast: ``u`` stays 0 and nothing fires."""
    left, right = "Place.L | Tracker.Moved_Left", "Place.R | Tracker.Moved_Right"
    check(engine, C33, [step(u=0.0), step(), step(u=1.0), step(u=-1.0)],
          [(None, N, D, left), (left, N, N, left),
           (left, N, ("Place.L -> Place.R [u > 0]",
                      "Tracker.Moved_Left -> Tracker.Moved_Right [in(Place.R)]"), right),
           (right, N, ("Place.R -> Place.L [u < 0]",
                       "Tracker.Moved_Right -> Tracker.Moved_Left [in(Place.L)]"), left)],
          contrast=([step(u=0.0)] * 4, [(None, N, D, left)] + [(left, N, N, left)] * 3))


def test_c34_in_in_a_state_action_airflow(engine: str) -> None:
    """C34, complete. INR second example: https://uk.mathworks.com/help/stateflow/ref/in.html;
    AIR "SpeedValue": https://jp.mathworks.com/help/stateflow/ug/model-air-temperature-controler.html
    SpeedValue executes after both fans, so ``airflow`` counts the fans switched on in the
    same tick."""
    during = "during: airflow = int(in(FAN1.On)) + int(in(FAN2.On))"
    temps = [100.0, 130.0, 160.0, 130.0, 100.0]
    runs = check(engine, air(during, False),
                 [step(power=False, temp=100.0), step(power=True),
                  *(step(temp=t) for t in temps)],
                 ["PowerOff", "PowerOn.FAN1.Off | PowerOn.FAN2.Off | PowerOn.SpeedValue",
                  "PowerOn.FAN1.Off | PowerOn.FAN2.Off | PowerOn.SpeedValue",
                  "PowerOn.FAN1.On | PowerOn.FAN2.Off | PowerOn.SpeedValue",
                  "PowerOn.FAN1.On | PowerOn.FAN2.On | PowerOn.SpeedValue",
                  "PowerOn.FAN1.On | PowerOn.FAN2.Off | PowerOn.SpeedValue",
                  "PowerOn.FAN1.Off | PowerOn.FAN2.Off | PowerOn.SpeedValue"])
    for lane in runs:
        assert [t.outputs["airflow"] for t in lane] == [0, 0, 0, 1, 2, 1, 0]
        assert [t.actions for t in lane[2:]] == [("PowerOn.SpeedValue.during",)] * 5
        assert [t.fired for t in lane[2:]] == [
            N, ("PowerOn.FAN1.Off -> PowerOn.FAN1.On [temp >= 120]",),
            ("PowerOn.FAN2.Off -> PowerOn.FAN2.On [temp >= 150]",),
            ("PowerOn.FAN2.On -> PowerOn.FAN2.Off [temp < 150]",),
            ("PowerOn.FAN1.On -> PowerOn.FAN1.Off [temp < 120]",)]


# ---------------------------------------------------------------- 4.7 temporal logic
C36 = head("c36") + """\
default: P
states:
  P:
    exit: pass
    default: A
    transitions:
      - {to: Q, condition: "after(3, tick)", action: pass}
    states:
      A:
        exit: pass
        transitions: [{to: B, condition: "after(1, tick)"}]
      B:
        exit: pass
        transitions: [{to: A, condition: "after(1, tick)"}]
  Q:
    entry: pass
"""


def test_c36_a_superstates_counter_runs_across_its_childrens_transitions(engine: str) -> None:
    """C36, rule. TL "Temporal Logic Operators" (associated state, reset on re-activation):
    https://uk.mathworks.com/help/stateflow/ug/using-temporal-logic-in-state-actions-and-transitions.html;
    after https://mathworks.com/help/stateflow/ref/after.html
    P's counter is not disturbed by its children: ``after(3, tick)`` fires at tick 3 although
    P.A was entered at tick 2."""
    check(engine, C36, [step()] * 4,
          [(None, N, D, "P.A"),
           ("P.A", ("P.A.exit",), ("P.A -> P.B [after(1, tick)]",), "P.B"),
           ("P.B", ("P.B.exit",), ("P.B -> P.A [after(1, tick)]",), "P.A"),
           ("P.A", ("P.A.exit", "P.exit", "P->Q.action", "Q.entry"), ("P -> Q [after(3, tick)]",),
            "Q")])


C37 = head("c37", "c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    default: A
    inner:
      - {to: A, condition: c}
    states:
      A:
        entry: pass
        exit: pass
        on:
          - when: every(2, tick)
            do: pass
      B:
        entry: pass
"""


def test_c37_a_childs_counter_restarts_when_it_is_reentered(engine: str) -> None:
    """C37, rule. TL:
    https://uk.mathworks.com/help/stateflow/ug/using-temporal-logic-in-state-actions-and-transitions.html;
    after https://mathworks.com/help/stateflow/ref/after.html ("since the associated state
    became active"). P's inner transition re-enters P.A at tick 3: ``every(2, tick)`` runs at
    ticks 2, 5, 7. Contrast: without the re-entry, at 2, 4, 6."""
    on, nothing = ("P.A", ("P.A.on[0]",), N, "P.A"), ("P.A", N, N, "P.A")
    start = (None, ("P.A.entry",), D, "P.A")
    check(engine, C37, [step(c=False), step(), step(), step(c=True), step(c=False), step(),
                        step(), step()],
          [start, nothing, on, ("P.A", ("P.A.exit", "P.A.entry"), ("P => P.A [c]",), "P.A"),
           nothing, on, nothing, on],
          contrast=([step(c=False)] * 8, [start, nothing, on, nothing, on, nothing, on, nothing]))


C38 = head("c38", "u: {scope: input, type: bool}") + """\
default: P
states:
  P:
    exit: pass
    default: B
    states:
      A:
        exit: pass
        transitions: [{to: Q, condition: "after(2, tick)"}]
      B:
        transitions: [{to: A, condition: u}]
  Q:
    entry: pass
"""


def test_c38_temporal_logic_counts_the_transitions_source(engine: str) -> None:
    """C38, rule. TL (the associated state is the source of the transition path):
    https://uk.mathworks.com/help/stateflow/ug/using-temporal-logic-in-state-actions-and-transitions.html
    P.A is entered at tick 1; the supertransition fires at tick 3 (P.A's counter 2), not at
    tick 2 (when P's counter is 2)."""
    check(engine, C38, [step(u=False), step(u=True), step(u=False), step()],
          [(None, N, D, "P.B"), ("P.B", N, ("P.B -> P.A [u]",), "P.A"), ("P.A", N, N, "P.A"),
           ("P.A", ("P.A.exit", "P.exit", "Q.entry"), ("P.A -> Q [after(2, tick)]",), "Q")])


def test_every_traced_example_has_a_test() -> None:
    """The 35 traced examples of the design's section 4 each have a test here."""
    have = {int(m.group(1)) for n in globals() if (m := re.match(r"test_c(\d\d)_", n))}
    want = {1, 2, *range(4, 16), *range(17, 35), 36, 37, 38}
    assert len(want) == 35 and have == want
