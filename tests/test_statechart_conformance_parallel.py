"""Conformance with Stateflow, continued: parallel states, ``in()`` and temporal logic in
superstates (design docs/design/hierarchy.md sections 4.5-4.7; conventions in
test_statechart_conformance.py)."""

from __future__ import annotations

import pytest
from statechart_helpers import ENGINES, D, N, check, head, step


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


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
