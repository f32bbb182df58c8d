"""The design's own choices where Stateflow's documentation does not decide, and the rules of
docs/design/hierarchy.md section 7 not pinned by a section 4 example: activity during entry, exit
and transition actions (7.3), entering a path through a parallel state (7.3), regions skipped after
their parallel parent was left and re-entered (7.6), deep history and explicit targets (7.8). Same
conventions and engines as test_statechart_conformance.py."""

from __future__ import annotations

import pytest
from statechart_helpers import ENGINES, D, N, check, head, step


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


# ------------------------------------------------- section 7 choices (the design's own rules)
ACTIVITY = head("activity", """
    go: {scope: input, type: bool}
    ea: {scope: output, type: bool}
    xa: {scope: output, type: bool}
    ta: {scope: output, type: bool}
    tb: {scope: output, type: bool}
    eb: {scope: output, type: bool}
""") + """\
default: A
states:
  A:
    entry: ea = in(A)
    exit: xa = in(A)
    transitions:
      - to: B
        condition: go
        action: |
          ta = in(A)
          tb = in(B)
  B:
    entry: eb = in(B)
"""


def test_s73_a_state_is_active_in_its_entry_and_exit_actions_only(engine: str) -> None:
    """Design 7.3 (PEE "Steps for Entering a State", marked active before the entry action:
    http://fr.mathworks.com/help/stateflow/ug/process-for-entering-executing-and-exiting-states.html?nocookie=true;
    EXT "Exit Actions", exit action before becoming inactive:
    https://mathworks.com/help/stateflow/ug/chart-exit-actions.html): ``in(A)`` holds in A's
    entry and exit actions; during the transition action neither A nor B is active."""
    runs = check(engine, ACTIVITY, [step(go=False), step(go=True)],
                 [(None, ("A.entry",), D, "A"),
                  ("A", ("A.exit", "A->B.action", "B.entry"), ("A -> B [go]",), "B")])
    for lane in runs:
        assert lane[1].outputs == {"ea": True, "xa": True, "ta": False, "tb": False, "eb": True}


def history_chart(kind: str) -> str:
    return head("hist", "go: {scope: input, type: bool}\n out: {scope: input, type: bool}\n"
                " back: {scope: input, type: bool}\n deep: {scope: input, type: bool}\n"
                " c: {scope: input, type: bool}") + f"""\
default: P
states:
  P:
    entry: pass
    history: {kind}
    default: A
    transitions:
      - {{to: Q, condition: out}}
    inner:
      - {{to_history: true, condition: c}}
    states:
      A:
        entry: pass
        exit: pass
        default: A1
        states:
          A1:
            entry: pass
            exit: pass
            transitions: [{{to: A2, condition: go}}]
          A2:
            entry: pass
            exit: pass
      B:
        entry: pass
  Q:
    transitions:
      - {{to: P, condition: back}}
      - {{to: P.B, condition: deep}}
"""


def test_s78_deep_history_restores_the_configuration_left(engine: str) -> None:
    """Design 7.8 (deep history, an extension of HJ
    https://uk.mathworks.com/help/stateflow/ug/recording-state-activity-with-history-junctions.html):
    P left from P.A.A2 is re-entered at P.A.A2; with shallow history at P.A and A's default."""
    setup = [step(go=False, out=False, back=False, deep=False, c=False), step(go=True),
             step(go=False, out=True), step(out=False, back=True)]
    check(engine, history_chart("deep"), setup,
          ["P.A.A1", "P.A.A2", ("P.A.A2", ("P.A.A2.exit", "P.A.exit"), ("P -> Q [out]",), "Q"),
           ("Q", ("P.entry", "P.A.entry", "P.A.A2.entry"), ("Q -> P [back]",), "P.A.A2")])
    check(engine, history_chart("shallow"), setup,
          ["P.A.A1", "P.A.A2", "Q",
           ("Q", ("P.entry", "P.A.entry", "P.A.A1.entry"), ("Q -> P [back]",), "P.A.A1")])


def test_s78_an_explicit_target_bypasses_history(engine: str) -> None:
    """Design 7.8, third item (HJM "How History Junctions Work":
    https://uk.mathworks.com/help/stateflow/ug/implement-state-memory.html): a transition to
    ``P.B`` enters P.B although P's history remembers P.A."""
    check(engine, history_chart("deep"),
          [step(go=False, out=False, back=False, deep=False, c=False), step(go=True),
           step(go=False, out=True), step(out=False, deep=True)],
          ["P.A.A1", "P.A.A2", "Q", ("Q", ("P.entry", "P.B.entry"), ("Q -> P.B [deep]",), "P.B")])


def test_s78_inner_transition_to_deep_history_restores_below_the_child(engine: str) -> None:
    """Design 7.8, last item (HJ "Tip", HJ20 "History Junctions and Inner Transitions":
    https://cs400-web.cs.wisc.edu/nchou/s/matlab-2020b/amd64_rhel7/help/stateflow/ug/history-junctions.html):
    P's inner transition to its history exits the active child P.A and re-enters it; with deep
    history P.A comes back at A2, with shallow history at A's default A1."""
    setup = [step(go=False, out=False, back=False, deep=False, c=False), step(go=True),
             step(go=False, c=True)]
    leave = ("P.A.A2.exit", "P.A.exit", "P.A.entry")
    check(engine, history_chart("deep"), setup,
          ["P.A.A1", "P.A.A2", ("P.A.A2", (*leave, "P.A.A2.entry"), ("P => (history) [c]",),
                                "P.A.A2")])
    check(engine, history_chart("shallow"), setup,
          ["P.A.A1", "P.A.A2", ("P.A.A2", (*leave, "P.A.A1.entry"), ("P => (history) [c]",),
                                "P.A.A1")])


REENTER = head("reenter", "c: {scope: input, type: bool}") + """\
default: P
states:
  P:
    entry: pass
    exit: pass
    decomposition: parallel
    states:
      R1:
        entry: pass
        exit: pass
        transitions:
          - {to: P, condition: c}
      R2:
        entry: pass
        during: pass
        exit: pass
"""


def test_s76_regions_after_a_transition_that_left_the_parallel_state_are_skipped(
        engine: str) -> None:
    """Design 7.6 (choice; PORD "Impact on Chart Behavior":
    https://uk.mathworks.com/help/stateflow/ug/control-state-execution-order.html): R1 leaves
    and re-enters P; R2, entered in this tick, does not execute in it."""
    both = "P.R1 | P.R2"
    check(engine, REENTER, [step(c=False), step(), step(c=True)],
          [(None, ("P.entry", "P.R1.entry", "P.R2.entry"), D, both),
           (both, ("P.R2.during",), N, both),
           (both, ("P.R2.exit", "P.R1.exit", "P.exit", "P.entry", "P.R1.entry", "P.R2.entry"),
            ("P.R1 -> P [c]",), both)])


PATH = head("path", "go: {scope: input, type: bool}\n c: {scope: input, type: bool}") + """\
default: {to: X, action: pass}
states:
  X:
    transitions:
      - {to: P.R2.y, condition: go}
  P:
    entry: pass
    decomposition: parallel
    transitions:
      - {to: P.R3, condition: c, action: pass}
    states:
      R1:
        entry: pass
        default: {to: a, action: pass}
        states:
          a: {entry: pass}
          b: {entry: pass}
      R2:
        entry: pass
        default: x
        states:
          x: {entry: pass}
          y: {entry: pass}
      R3:
        entry: pass
        exit: pass
"""


def test_s73_entering_a_path_through_a_parallel_state(engine: str) -> None:
    """Design 7.3, "Enter a path" (R14-ENT
    https://globec.whoi.edu/data/matlabr14sp2/help/toolbox/stateflow/help.jar:semantics13.html;
    PEE step 2): earlier regions are entered with their defaults before the one on the path,
    which continues down the path (R2's default is not taken), later ones after it. Then an
    outer transition of P to its own child exits and re-enters P (design 7.4)."""
    cfg = "P.R1.a | P.R2.y | P.R3"
    check(engine, PATH, [step(go=False, c=False), step(go=True), step(go=False, c=True)],
          [(None, ("default.action",), D, "X"),
           ("X", ("P.entry", "P.R1.entry", "P.R1.default.action", "P.R1.a.entry", "P.R2.entry",
                  "P.R2.y.entry", "P.R3.entry"), ("X -> P.R2.y [go]",), cfg),
           (cfg, ("P.R3.exit", "P->P.R3.action", "P.entry", "P.R1.entry", "P.R1.default.action",
                  "P.R1.a.entry", "P.R2.entry", "P.R2.x.entry", "P.R3.entry"),
            ("P -> P.R3 [c]",), "P.R1.a | P.R2.x | P.R3")])


def deep_parallel(kind: str) -> str:
    return head("deep_par", "a: {scope: input, type: bool}\n b: {scope: input, type: bool}\n"
                " out: {scope: input, type: bool}") + f"""\
default: P
states:
  P:
    history: {kind}
    default: A
    transitions:
      - {{to: Q, condition: out}}
    states:
      A:
        decomposition: parallel
        states:
          R1:
            default: x
            states:
              x: {{transitions: [{{to: y, condition: a}}]}}
              y: {{entry: pass}}
          R2:
            default: z
            states:
              z: {{transitions: [{{to: w, condition: b}}]}}
              w: {{entry: pass}}
      B: {{}}
  Q:
    transitions:
      - {{to: P, condition: not out}}
"""


def test_s78_deep_history_restores_every_region_of_a_parallel_child(engine: str) -> None:
    """Design 7.8, deep history: "enters every parallel child, each restored the same way".
    With shallow history the parallel child's regions take their defaults."""
    steps = [step(a=False, b=False, out=False), step(a=True, b=True), step(a=False, b=False),
             step(out=True), step(out=False)]
    left = "P.A.R1.y | P.A.R2.w"
    check(engine, deep_parallel("deep"), steps,
          ["P.A.R1.x | P.A.R2.z",
           ("P.A.R1.x | P.A.R2.z", ("P.A.R1.y.entry", "P.A.R2.w.entry"),
            ("P.A.R1.x -> P.A.R1.y [a]", "P.A.R2.z -> P.A.R2.w [b]"), left),
           left, "Q", ("Q", ("P.A.R1.y.entry", "P.A.R2.w.entry"), ("Q -> P [not out]",), left)])
    check(engine, deep_parallel("shallow"), steps,
          ["P.A.R1.x | P.A.R2.z", left, left, "Q",
           ("Q", N, ("Q -> P [not out]",), "P.A.R1.x | P.A.R2.z")])


DEEP_INSIDE = head("deep_inside", """
    go: {scope: input, type: bool}
    sw: {scope: input, type: bool}
    ret: {scope: input, type: bool}
    out: {scope: input, type: bool}
""") + """\
default: P
states:
  P:
    history: deep
    default: A
    transitions:
      - {to: Q, condition: out}
    states:
      A:
        default: A1
        transitions:
          - {to: B, condition: sw}
        states:
          A1:
            entry: pass
            transitions: [{to: A2, condition: go}]
          A2:
            entry: pass
      B:
        entry: pass
        transitions:
          - {to: A, condition: ret}
  Q:
    transitions:
      - {to: P, condition: not out}
"""


def test_s78_deep_history_acts_only_through_the_history_entry(engine: str) -> None:
    """Design 7.8, deep history: an entry of an inner superstate that is not part of P's
    history entry (here ``P.B -> P.A``, inside P) uses that superstate's own default; P's
    history entry later restores the configuration P was left in."""
    check(engine, DEEP_INSIDE,
          [step(go=False, sw=False, ret=False, out=False), step(go=True),
           step(go=False, sw=True), step(sw=False, ret=True), step(ret=False, go=True),
           step(go=False, out=True), step(out=False)],
          ["P.A.A1", "P.A.A2", ("P.A.A2", ("P.B.entry",), ("P.A -> P.B [sw]",), "P.B"),
           ("P.B", ("P.A.A1.entry",), ("P.B -> P.A [ret]",), "P.A.A1"),
           ("P.A.A1", ("P.A.A2.entry",), ("P.A.A1 -> P.A.A2 [go]",), "P.A.A2"), "Q",
           ("Q", ("P.A.A2.entry",), ("Q -> P [not out]",), "P.A.A2")])
