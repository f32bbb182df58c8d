"""Conformance with Stateflow, continued: inner transitions and history (design
docs/design/hierarchy.md sections 4.3 and 4.4; conventions in test_statechart_conformance.py)."""

from __future__ import annotations

import pytest
from statechart_helpers import ENGINES, RESET, D, N, check, head, step


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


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
