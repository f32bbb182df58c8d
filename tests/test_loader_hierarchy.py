"""The loader on hierarchical charts (issue #12, docs/design/hierarchy.md sections 5, 6, 8, 11):
the model it builds (full paths, pre-order, execution order, defaults, history, inner
transitions, ``in()``, labels, random call sites) and one test per loader error of section 11,
each asserting the exact located line.

Path resolution follows Stateflow's rule for ``in()`` ("Check State Activity by Using the in
Operator": the search starts at the scope and goes up to the chart, and must find exactly one
state); parallel execution order follows "Execution Order for Parallel States"; history follows
"Record State Activity by Using History Junctions"."""

from __future__ import annotations

import pytest
from conftest import load_errors, load_text

from ncs_fsm.chart.lang import ir
from ncs_fsm.chart.lang.parse import rewrite_in
from ncs_fsm.chart.model import ChartModel, StateDef
from ncs_fsm.chart.yamlio import MAX_YAML_DEPTH

# The ARQ sender of design 5.2, shortened, beside a parallel link (design 5.3).
BASE = """\
chart: h
sample_time: 0.1
data:
  x: {scope: input, type: bool}
  y: {scope: output, type: int}
default: Connected
states:
  Connected:
    default: Idle
    history: shallow
    transitions:
      - to: Link
        condition: not x
    states:
      Idle:
        transitions:
          - to: WaitAck
      WaitAck:
        transitions:
          - to: Idle
            condition: x
  Link:
    decomposition: parallel
    transitions:
      - to: Connected
        condition: x
    states:
      Outage:
        default: Up
        states:
          Up:
            transitions:
              - to: Down
          Down: {}
      Loss:
        default: Pass
        states:
          Pass:
            during: y = 1
"""


def mutate(old: str, new: str, text: str = BASE) -> tuple[str, int]:
    """``text`` with ``old`` replaced by ``new`` once, and the line where ``new`` starts."""
    assert text.count(old) == 1, old
    at = text.index(old)
    return text.replace(old, new), text[:at].count("\n") + 1


def state(model: ChartModel, path: str) -> StateDef:
    return model.state(path)


def actives(x: object) -> list[str]:
    return [n.path for n in ir.nodes(x) if isinstance(n, ir.Active)]


# ---------------------------------------------------------------- the model
def test_paths_pre_order_parents_and_children() -> None:
    m = load_text(BASE)
    assert [s.name for s in m.states] == [
        "Connected", "Connected.Idle", "Connected.WaitAck", "Link", "Link.Outage",
        "Link.Outage.Up", "Link.Outage.Down", "Link.Loss", "Link.Loss.Pass"]
    assert m.roots == ("Connected", "Link") and m.decomposition == "exclusive"
    assert m.hierarchical
    c = state(m, "Connected")
    assert (c.parent, c.children, c.decomposition, c.history) == (
        None, ("Connected.Idle", "Connected.WaitAck"), "exclusive", "shallow")
    assert c.default is not None and c.default.target == "Connected.Idle"
    link = state(m, "Link")
    assert (link.decomposition, link.default, link.children) == (
        "parallel", None, ("Link.Outage", "Link.Loss"))
    assert [state(m, p).order for p in link.children] == [1, 2]
    up = state(m, "Link.Outage.Up")
    assert (up.short, up.parent, up.decomposition, up.order) == ("Up", "Link.Outage", "leaf", 0)
    assert m.children(None) == ("Connected", "Link")
    assert m.children("Link.Outage") == ("Link.Outage.Up", "Link.Outage.Down")


def test_targets_are_full_paths_and_labels_use_them() -> None:
    text = BASE.replace("          - to: WaitAck\n",
                        "          - to: WaitAck\n            action: y = 2\n")
    m = load_text(text)
    tr = state(m, "Connected.Idle").transitions[0]
    assert (tr.source, tr.target, tr.inner) == ("Connected.Idle", "Connected.WaitAck", False)
    assert tr.label == "Connected.Idle -> Connected.WaitAck"
    assert tr.action is not None and tr.action.label == "Connected.Idle->Connected.WaitAck.action"
    assert state(m, "Connected").transitions[0].target == "Link"
    assert state(m, "Link.Outage.Up").transitions[0].target == "Link.Outage.Down"
    assert m.warnings == ()


def test_state_and_default_action_labels() -> None:
    text = BASE.replace("    default: Idle\n", "    default:\n      to: Idle\n      action: y = 3\n"
                        ).replace("      WaitAck:\n", "      WaitAck:\n        entry: y = 4\n"
                                  "        exit: y = 5\n        on:\n"
                                  "          - when: every(2, tick)\n            do: y = 6\n")
    m = load_text(text)
    c = state(m, "Connected")
    assert c.default is not None and c.default.action is not None
    assert c.default.action.label == "Connected.default.action"
    w = state(m, "Connected.WaitAck")
    assert w.entry is not None and w.entry.label == "Connected.WaitAck.entry"
    assert w.exit is not None and w.exit.label == "Connected.WaitAck.exit"
    assert w.on[0].body.label == "Connected.WaitAck.on[0]"
    assert isinstance(w.on[0].when, ir.Temporal) and w.on[0].when.state == "Connected.WaitAck"


def test_temporal_logic_is_bound_to_the_full_path_of_its_state() -> None:
    text = BASE.replace("            condition: x\n  Link",
                        "            condition: after(3, tick)\n  Link").replace(
        "        condition: not x\n", "        condition: not x and after(2, tick)\n")
    m = load_text(text)
    cond = state(m, "Connected.WaitAck").transitions[0].condition
    assert isinstance(cond, ir.Temporal) and cond.state == "Connected.WaitAck"
    outer = state(m, "Connected").transitions[0].condition
    assert [n.state for n in ir.nodes(outer) if isinstance(n, ir.Temporal)] == ["Connected"]


def test_parallel_chart_with_order() -> None:
    text = """\
chart: p
sample_time: 1
decomposition: parallel
data:
  y: {scope: output, type: int}
states:
  A:
    order: 2
    during: y = 1
  B:
    order: 3
  C:
    order: 1
    decomposition: parallel
    states:
      X: {order: 2}
      Z: {order: 1}
"""
    m = load_text(text)
    assert m.decomposition == "parallel" and m.default is None
    assert m.roots == ("C", "A", "B")
    assert [s.name for s in m.states] == ["C", "C.Z", "C.X", "A", "B"]
    assert [s.order for s in m.states] == [1, 1, 2, 2, 3]
    assert state(m, "C").children == ("C.Z", "C.X")
    assert m.warnings == ()


def test_parallel_children_without_order_run_in_file_order() -> None:
    m = load_text(BASE)
    assert [state(m, p).order for p in ("Link.Outage", "Link.Loss")] == [1, 2]
    assert state(m, "Connected.Idle").order == 0  # an exclusive parent's child


def test_inner_transitions() -> None:
    text = BASE.replace("    history: shallow\n", """\
    history: shallow
    inner:
      - to: WaitAck
        condition: x
        action: y = 7
      - to_history: true
        condition_action: y = 8
""").replace("          Down: {}\n",
              "          Down:\n            inner: [{to: Down, action: y = 9}]\n")
    m = load_text(text)
    a, b = state(m, "Connected").inner
    assert (a.source, a.target, a.inner, a.to_history, a.index) == (
        "Connected", "Connected.WaitAck", True, False, 0)
    assert a.label == "Connected => Connected.WaitAck [x]"
    assert a.action is not None and a.action.label == "Connected=>Connected.WaitAck.action"
    assert (b.target, b.to_history, b.index, b.label) == (
        "Connected", True, 1, "Connected => (history)")
    assert b.condition_action is not None
    assert b.condition_action.label == "Connected=>(history).condition_action"
    (d,) = state(m, "Link.Outage.Down").inner
    assert (d.source, d.target) == ("Link.Outage.Down", "Link.Outage.Down")
    assert d.action is not None and d.action.label == "Link.Outage.Down=>Link.Outage.Down.action"


@pytest.mark.parametrize(("where", "text", "expected"), [
    ("state action: the state itself", ("            during: y = 1",
                                        "            during: y = 1 if in(Pass) else 2"),
     ("Link.Loss.Pass", "during", "Link.Loss.Pass")),
    ("outer transition: the source's parent", ("            condition: x\n  Link",
                                               "            condition: in(Idle)\n  Link"),
     ("Connected.WaitAck", "transition", "Connected.Idle")),
    ("outer transition of a top-level state: the chart", ("        condition: not x\n",
                                                          "        condition: in(Link.Loss)\n"),
     ("Connected", "transition", "Link.Loss")),
    ("up to the chart", ("            during: y = 1",
                         "            during: y = 1 if in(Connected.Idle) else 2"),
     ("Link.Loss.Pass", "during", "Connected.Idle")),
    ("absolute", ("            during: y = 1", "            during: y = 1 if in(/Link) else 2"),
     ("Link.Loss.Pass", "during", "Link")),
    ("a sibling region", ("            during: y = 1",
                          "            during: y = 1 if in(Outage.Down) else 2"),
     ("Link.Loss.Pass", "during", "Link.Outage.Down")),
])
def test_in_scopes(where: str, text: tuple[str, str], expected: tuple[str, str, str]) -> None:
    m = load_text(mutate(*text)[0])
    st = state(m, expected[0])
    x = st.during if expected[1] == "during" else st.transitions[0].condition
    assert actives(x) == [expected[2]], where


def test_in_inside_an_inner_transition_and_a_default_action_search_from_the_state() -> None:
    text = BASE.replace("    history: shallow\n", "    history: shallow\n"
                        "    inner: [{to: WaitAck, condition: in(Idle)}]\n").replace(
        "    default: Idle\n", "    default:\n      to: Idle\n      action: y = int(in(WaitAck))\n")
    m = load_text(text)
    c = state(m, "Connected")
    assert actives(c.inner[0].condition) == ["Connected.Idle"]
    assert c.default is not None and actives(c.default.action) == ["Connected.WaitAck"]


def test_in_keeps_the_line_of_a_multi_line_action() -> None:
    text, line = mutate("            during: y = 1", "            during: |\n              y = 1\n"
                        "              y = 2 if in(Nowhere) else 3")
    assert load_errors(text) == [
        f"x.yaml:{line + 2}: states.Link.states.Loss.states.Pass.during: unknown state 'Nowhere'"]


def test_random_sites_follow_the_order_of_design_section_8() -> None:
    text = """\
chart: sites
sample_time: 0.1
data:
  y: {scope: output, type: double}
default:
  to: P
  action: y = rand()
states:
  P:
    entry: y = rand()
    during: y = rand()
    exit: y = rand()
    on:
      - when: every(2, tick)
        do: y = rand()
    transitions:
      - to: Q
        condition: rand() < 0.5
        condition_action: y = rand()
        action: y = rand()
    inner:
      - to: B
        condition: rand() < 0.5
        action: y = rand()
    default:
      to: A
      action: y = rand()
    states:
      A:
        entry: y = rand()
        transitions: [{to: B, condition: rand() < 0.1}]
      B:
        during: y = rand()
  Q:
    during: y = rand()
    transitions: [{to: P}]
"""
    m = load_text(text)

    def sites(x: object) -> list[int]:
        return [n.site for n in ir.nodes(x) if isinstance(n, ir.Rand)]

    p, a, b, q = (state(m, n) for n in ("P", "P.A", "P.B", "Q"))
    assert p.default is not None and m.default is not None
    order = [p.on[0].body, p.transitions[0].condition, p.transitions[0].condition_action,
             p.transitions[0].action, p.inner[0].condition, p.inner[0].action, p.entry,
             p.during, p.exit, p.default.action, a.transitions[0].condition, a.entry, b.during,
             q.during, m.default.action]
    assert [sites(x) for x in order] == [[i] for i in range(15)]
    assert m.rand_sites == 15


def test_a_flat_chart_has_the_defaults_of_the_new_fields() -> None:
    m = load_text("chart: f\nsample_time: 1\ndefault: A\nstates:\n  A:\n    transitions: "
                  "[{to: B}]\n  B: {}\n")
    assert not m.hierarchical and m.roots == ("A", "B") and m.decomposition == "exclusive"
    for s in m.states:
        assert (s.parent, s.children, s.decomposition, s.default, s.history, s.order,
                s.inner) == (None, (), "leaf", None, None, 0, ())
    assert m.states[0].transitions[0].label == "A -> B"


def test_state_nesting_is_bounded_by_max_yaml_depth() -> None:
    def chart(levels: int) -> str:
        lines = ["chart: deep", "sample_time: 1", "default: S0", "states:"]
        for i in range(levels):
            pad = "  " * (2 * i + 1)
            lines += [f"{pad}S{i}:", f"{pad}  entry: pass"]
            if i + 1 < levels:
                lines += [f"{pad}  default: S{i + 1}", f"{pad}  states:"]
        return "\n".join(lines) + "\n"

    deepest = (MAX_YAML_DEPTH - 1) // 2  # each level is a 'states:' mapping and a state
    m = load_text(chart(deepest))
    assert len(m.states) == deepest and m.states[-1].name.count(".") == deepest - 1
    errors = load_errors(chart(deepest + 1))
    assert len(errors) == 1 and "limit max_yaml_depth (64) exceeded" in errors[0]


# ------------------------------------------------------------ loader errors
P = "states.Connected"
W = "states.Connected.states.WaitAck"
UP = "states.Link.states.Outage.states.Up"

ERRORS = [
    # (case of design section 11, old text, new text, line offset in new, place, message)
    ("unknown target path", "          - to: WaitAck", "          - to: Connected.WaitAk", 0,
     "states.Connected.states.Idle.transitions[0].to",
     "unknown state 'Connected.WaitAk'; did you mean 'Connected.WaitAck'?"),
    ("unknown target name", "          - to: WaitAck", "          - to: WaitAk", 0,
     "states.Connected.states.Idle.transitions[0].to",
     "unknown state 'WaitAk'; did you mean 'WaitAck'?"),
    ("unknown name given without its superstate", "              - to: Down",
     "              - to: Pass", 0, f"{UP}.transitions[0].to",
     "unknown state 'Pass'; did you mean 'Loss.Pass'?"),
    ("ambiguous path", "  Link:\n", "  Idle: {}\n  Link:\n", -2, f"{W}.transitions[0].to",
     "'Idle' is ambiguous here: it names '/Connected.Idle' and '/Idle'; write "
     "'Connected.Idle' or '/Idle'"),
    ("bad path syntax", "          - to: WaitAck", "          - to: Connected..WaitAck", 0,
     "states.Connected.states.Idle.transitions[0].to",
     "'Connected..WaitAck' is not a state path (names joined by '.', optionally starting "
     "with '/')"),
    ("unknown absolute path", "          - to: WaitAck", "          - to: /WaitAck", 0,
     "states.Connected.states.Idle.transitions[0].to",
     "unknown state '/WaitAck'; did you mean '/Connected.WaitAck'?"),
    ("unknown in() path", "            condition: x\n  Link",
     "            condition: x and in(Outage.Dwn)\n  Link", 0, f"{W}.transitions[0].condition",
     "unknown state 'Outage.Dwn'; did you mean 'Link.Outage.Down'?"),
    ("in() of a name given without its superstate", "            during: y = 1",
     "            during: y = 1 if in(Idle) else 2", 0,
     "states.Link.states.Loss.states.Pass.during",
     "unknown state 'Idle'; did you mean 'Connected.Idle'?"),
    ("in() on an outer transition of a top-level state searches from the chart",
     "        condition: not x\n", "        condition: not x and in(Idle)\n", 0,
     "states.Connected.transitions[0].condition",
     "unknown state 'Idle'; did you mean 'Connected.Idle'?"),
    ("in() in the chart's default action searches from the chart", "default: Connected\n",
     "default:\n  to: Connected\n  action: y = int(in(Idle))\n", 2, "default.action",
     "unknown state 'Idle'; did you mean 'Connected.Idle'?"),
    ("in() in a function", "  y: {scope: output, type: int}\n",
     "  y: {scope: output, type: int}\nfunctions:\n  f:\n    outputs: {r: bool}\n"
     "    body: r = in(Connected)\n", 4, "functions.f.body",
     "in() is not allowed inside functions; test the state where the function is called and "
     "pass the result"),
    ("in() as a statement", "            during: y = 1", "            during: in(Pass)", 0,
     "states.Link.states.Loss.states.Pass.during",
     "in() is a test of a state; use it in a condition or an expression"),
    ("in() without a path", "            during: y = 1",
     "            during: y = 1 if in() else 2", 0, "states.Link.states.Loss.states.Pass.during",
     "in() takes one state path, e.g. in(Connected.Idle)"),
    ("the internal name of in()", "            during: y = 1",
     "            during: y = 1 if __in_state__('Pass') else 2", 0,
     "states.Link.states.Loss.states.Pass.during",
     "dunder names like '__in_state__' are not allowed in charts"),
    ("x in (...) stays a comparison", "            during: y = 1",
     "            during: y = 1 if y in (1, 2) else 2", 0,
     "states.Link.states.Loss.states.Pass.during", "comparison In is not allowed"),
    ("superstate without a default", "    default: Idle\n", "", 0, P,
     "'Connected' has substates but no 'default:'; add 'default: Idle' (its first substate)"),
    ("chart without a default", "default: Connected\n", "", -5, "default",
     "missing required key 'default'"),
    ("default on a parallel state", "    decomposition: parallel\n",
     "    decomposition: parallel\n    default: Outage\n", 1, "states.Link.default",
     "a parallel state enters all its substates; remove 'default'"),
    ("default not a direct child", "    default: Idle\n", "    default: WaitAk\n", 0,
     "states.Connected.default.to",
     "the default of 'Connected' must be one of its substates: Idle, WaitAck; did you mean "
     "'WaitAck'?"),
    ("default elsewhere in the chart", "    default: Idle\n", "    default: /Link\n", 0,
     "states.Connected.default.to",
     "the default of 'Connected' must be one of its substates: Idle, WaitAck"),
    ("chart default below the top level", "default: Connected\n",
     "default: Connected.Idle\n", 0, "default.to",
     "the default must be a top-level state: Connected, Link"),
    ("default on a leaf", "          Down: {}", "          Down: {default: Up}", 0,
     "states.Link.states.Outage.states.Down.default",
     "'Link.Outage.Down' has no substates; remove 'default'"),
    ("history on a leaf", "          Down: {}", "          Down: {history: deep}", 0,
     "states.Link.states.Outage.states.Down.history",
     "history needs substates: 'Link.Outage.Down' has none; remove 'history', or put it on the "
     "superstate whose substate to remember"),
    ("history on a parallel state", "    decomposition: parallel\n",
     "    decomposition: parallel\n    history: shallow\n", 1, "states.Link.history",
     "history is not allowed in a parallel state (Stateflow has no history junction inside "
     "parallel states)"),
    ("decomposition on a leaf", "          Down: {}", "          Down: {decomposition: parallel}",
     0, "states.Link.states.Outage.states.Down.decomposition",
     "'Link.Outage.Down' has no substates; remove 'decomposition'"),
    ("empty states", "          Down: {}", "          Down: {states: {}}", 0,
     "states.Link.states.Outage.states.Down.states",
     "'Link.Outage.Down' has no substates under 'states:'; add some or remove 'states:'"),
    ("order under an exclusive parent", "          Down: {}", "          Down: {order: 1}", 0,
     "states.Link.states.Outage.states.Down.order",
     "'order' sets the execution order of parallel states; 'Link.Outage' is exclusive"),
    ("order under the exclusive chart", "    decomposition: parallel\n",
     "    decomposition: parallel\n    order: 1\n", 1, "states.Link.order",
     "'order' sets the execution order of parallel states; the chart is exclusive"),
    ("order on some siblings only", "      Outage:\n", "      Outage:\n        order: 1\n", 9,
     "states.Link.states.Loss",
     "give 'order' to every substate of 'Link' or to none (missing on 'Loss')"),
    ("order below 1", "      Loss:\n", "      Loss:\n        order: 0\n", 1,
     "states.Link.states.Loss.order", "expected an integer of at least 1, got 0"),
    ("transition between parallel regions", "              - to: Down",
     "              - to: Loss.Pass", 0, f"{UP}.transitions[0].to",
     "a transition cannot go from 'Link.Outage.Up' to 'Link.Loss.Pass': they are in parallel "
     "regions of 'Link'; let 'Link.Loss' react instead, with a transition inside it whose "
     "condition tests in(Link.Outage.Up) or data the two regions share"),
    ("self-transition of a parallel child", "        default: Up\n",
     "        default: Up\n        transitions: [{to: Outage}]\n", 1,
     "states.Link.states.Outage.transitions[0].to",
     "'Link.Outage' is a parallel region: it cannot be left and re-entered on its own; to "
     "restart its substates, use an inner transition of 'Link.Outage' to one of them; to "
     "restart every region, leave and re-enter 'Link'"),
    ("from inside a region to the region", "              - to: Down",
     "              - to: /Link.Outage", 0, f"{UP}.transitions[0].to",
     "'Link.Outage' is a parallel region: it cannot be left and re-entered on its own; to "
     "restart its substates, use an inner transition of 'Link.Outage' to one of them; to "
     "restart every region, leave and re-enter 'Link'"),
    ("inner transition target not a descendant", "    history: shallow\n",
     "    history: shallow\n    inner: [{to: Link}]\n", 1, "states.Connected.inner[0].to",
     "an inner transition of 'Connected' must go to one of its substates (or to itself if it "
     "has none); 'Link' is not inside 'Connected'"),
    ("inner transition of a leaf elsewhere", "          Down: {}",
     "          Down: {inner: [{to: Up}]}", 0, "states.Link.states.Outage.states.Down.inner[0].to",
     "an inner transition of 'Link.Outage.Down' must go to one of its substates (or to itself "
     "if it has none); 'Link.Outage.Up' is not inside 'Link.Outage.Down'"),
    ("inner self-loop on a superstate", "    history: shallow\n",
     "    history: shallow\n    inner: [{to: Connected}]\n", 1, "states.Connected.inner[0].to",
     "an inner transition of a superstate goes to a substate or to its history, not to the "
     "superstate itself"),
    ("inner transitions on a parallel state", "    decomposition: parallel\n",
     "    decomposition: parallel\n    inner: [{to: Outage}]\n", 1, "states.Link.inner",
     "inner transitions are for exclusive states; 'Link' is parallel"),
    ("inner with to and to_history", "    history: shallow\n",
     "    history: shallow\n    inner:\n      - {to: Idle, to_history: true}\n", 2,
     "states.Connected.inner[0]",
     "an inner transition needs exactly one of 'to' and 'to_history: true'"),
    ("inner with neither", "    history: shallow\n",
     "    history: shallow\n    inner:\n      - {condition: x}\n", 2, "states.Connected.inner[0]",
     "an inner transition needs exactly one of 'to' and 'to_history: true'"),
    ("to_history without history", "    history: shallow\n",
     "    inner:\n      - to_history: true\n", 1, "states.Connected.inner[0].to_history",
     "'Connected' has no history; add 'history: shallow' to 'Connected'"),
    ("to_history on a leaf", "          Down: {}",
     "          Down: {inner: [{to_history: true}]}", 0,
     "states.Link.states.Outage.states.Down.inner[0].to_history",
     "'Link.Outage.Down' has no substates, so no history to go to"),
    ("to_history false", "    history: shallow\n",
     "    history: shallow\n    inner: [{to_history: false}]\n", 1,
     "states.Connected.inner[0].to_history", "expected true, got a boolean"),
    ("temporal logic in a nested default action", "    default: Idle\n",
     "    default:\n      to: Idle\n      action: y = 1 if after(2, tick) else 0\n", 2,
     "states.Connected.default.action",
     "temporal logic (after) is not allowed here; use it in state actions or transition "
     "conditions"),
    ("unknown key of an inner transition", "    history: shallow\n",
     "    history: shallow\n    inner: [{to: Idle, when: x}]\n", 1,
     "states.Connected.inner[0].when",
     "unknown key 'when'; allowed: to, to_history, event, condition, condition_action, action"),
    ("unknown event of an inner transition", "    history: shallow\n",
     "    history: shallow\n    inner: [{to: Idle, event: go}]\n", 1,
     "states.Connected.inner[0].event", "unknown event 'go'; declare it under 'events:'"),
    ("a bad decomposition", "    decomposition: parallel\n", "    decomposition: and\n", 0,
     "states.Link.decomposition", "'and' is not allowed; allowed: exclusive, parallel"),
]


@pytest.mark.parametrize(("case", "old", "new", "offset", "place", "message"), ERRORS,
                         ids=[e[0] for e in ERRORS])
def test_loader_error(case: str, old: str, new: str, offset: int, place: str,
                      message: str) -> None:
    text, line = mutate(old, new)
    assert load_errors(text) == [f"x.yaml:{line + offset}: {place}: {message}"], case


def test_ambiguous_in_path() -> None:
    text, line = mutate("          - to: WaitAck\n",
                        "          - to: WaitAck\n            condition: in(Idle)\n")
    text = text.replace("          - to: Idle\n", "          - to: /Connected.Idle\n") + \
        "  Idle:\n    transitions: [{to: Connected}]\n"
    assert load_errors(text) == [
        f"x.yaml:{line + 1}: states.Connected.states.Idle.transitions[0].condition: 'Idle' is "
        "ambiguous here: it names '/Connected.Idle' and '/Idle'; write 'Connected.Idle' or "
        "'/Idle'"]


PARALLEL = """\
chart: p
sample_time: 1
decomposition: parallel
states:
  A:
    order: 1
  B:
    order: 2
"""


def test_default_on_a_parallel_chart() -> None:
    assert load_errors(PARALLEL.replace("states:", "default: A\nstates:")) == [
        "x.yaml:4: default: a parallel chart enters all its top-level states; remove 'default'"]


@pytest.mark.parametrize(("a", "b", "line", "message"), [
    (2, 2, 8, "the orders of the top-level states must be 1..2 once each; 2 is used twice"),
    (1, 3, 8, "the orders of the top-level states must be 1..2 once each; 3 is out of range"),
])
def test_order_not_one_to_n(a: int, b: int, line: int, message: str) -> None:
    text = PARALLEL.replace("order: 1", f"order: {a}").replace("order: 2", f"order: {b}")
    assert load_errors(text) == [f"x.yaml:{line}: states.B.order: {message}"]


def test_order_used_twice_in_a_superstate() -> None:
    text = BASE.replace("      Outage:\n", "      Outage:\n        order: 2\n").replace(
        "      Loss:\n", "      Loss:\n        order: 2\n")
    assert load_errors(text) == [
        "x.yaml:37: states.Link.states.Loss.order: the orders of the substates of 'Link' must "
        "be 1..2 once each; 2 is used twice"]


def test_order_on_some_top_level_states_only() -> None:
    assert load_errors(PARALLEL.replace("    order: 2\n", "    entry: pass\n")) == [
        "x.yaml:8: states.B: give 'order' to every top-level state or to none (missing on 'B')"]


def test_transition_between_parallel_top_level_states() -> None:
    text = PARALLEL.replace("  B:\n", "    transitions: [{to: B}]\n  B:\n")
    assert load_errors(text) == [
        "x.yaml:7: states.A.transitions[0].to: a transition cannot go from 'A' to 'B': they are "
        "in parallel regions of the chart; let 'B' react instead, with a transition inside it "
        "whose condition tests in(A) or data the two regions share"]


def test_a_parallel_region_that_is_parallel_gets_advice_it_can_follow() -> None:
    """Review finding: the advice "use an inner transition of 'Top'" cannot be followed when
    'Top' is parallel (inner transitions are for exclusive states)."""
    text = ("chart: s\nsample_time: 1\ndecomposition: parallel\nstates:\n  Top:\n"
            "    decomposition: parallel\n    states:\n      L:\n        default: X\n"
            "        states:\n          X:\n            transitions: [{to: /Top}]\n"
            "      R: {}\n  Side: {}\n")
    assert load_errors(text) == [
        "x.yaml:12: states.Top.states.L.states.X.transitions[0].to: 'Top' is a parallel region: "
        "it cannot be left and re-entered on its own; to restart one of its regions, use a "
        "transition inside that region"]


def test_the_ambiguity_message_lists_every_match() -> None:
    text = """\
chart: a
sample_time: 1
default: A
states:
  A:
    default: X
    states:
      X:
        transitions: [{to: Y}]
      Y:
        default: X
        states:
          X: {}
  X:
    transitions: [{to: A}]
"""
    errors = load_errors(text.replace("[{to: Y}]", "[{to: Y.X}]").replace(
        "          X: {}", "          X:\n            transitions: [{to: X}]"))
    assert errors == [
        "x.yaml:14: states.A.states.Y.states.X.transitions[0].to: 'X' is ambiguous here: "
        "it names '/A.Y.X' and '/A.X' and '/X'; write 'Y.X' or 'A.X' or '/X'"]


def test_several_errors_are_collected_and_sorted_by_line() -> None:
    text = BASE.replace("    default: Idle\n", "").replace("          - to: WaitAck",
                                                           "          - to: Nowhere")
    assert load_errors(text) == [
        "x.yaml:9: states.Connected: 'Connected' has substates but no 'default:'; add "
        "'default: Idle' (its first substate)",
        "x.yaml:16: states.Connected.states.Idle.transitions[0].to: unknown state 'Nowhere'; "
        "allowed: Connected, Connected.Idle, Connected.WaitAck, Idle, Link, Link.Loss, "
        "Link.Loss.Pass, Link.Outage, Link.Outage.Down, Link.Outage.Up, WaitAck"]


# ---------------------------------------------------------------- warnings
def test_unreachable_substate_warning() -> None:
    text, line = mutate("      WaitAck:\n", "      Lost: {}\n      WaitAck:\n")
    m = load_text(text)
    assert m.warnings == (
        f"x.yaml:{line}: states.Connected.states.Lost: warning: state 'Connected.Lost' is "
        "unreachable (no transition, default or history leads to it)",)


def test_reachability_through_defaults_parallel_children_and_ancestors() -> None:
    # Link is reached only by the transition into one of its regions' states; its other
    # region is reached as a parallel sibling and Connected.WaitAck by its parent's default
    text = """\
chart: r
sample_time: 1
default: A
states:
  A:
    transitions: [{to: Link.Outage.Down}]
  Link:
    decomposition: parallel
    states:
      Outage:
        default: Up
        states:
          Up: {}
          Down: {}
      Loss:
        default: Pass
        states:
          Pass: {}
          Never: {}
"""
    m = load_text(text)
    assert m.warnings == (
        "x.yaml:19: states.Link.states.Loss.states.Never: warning: state 'Link.Loss.Never' is "
        "unreachable (no transition, default or history leads to it)",)


def test_a_flat_chart_keeps_its_reachability_message() -> None:
    m = load_text("chart: f\nsample_time: 1\ndefault: A\nstates:\n  A: {}\n  B: {}\n")
    assert m.warnings == ("x.yaml:6: states.B: warning: state 'B' is unreachable (no "
                          "transition leads to it)",)


# ------------------------------------------------------- the in() rewrite (design 6.4)
@pytest.mark.parametrize(("text", "out"), [
    ("in(A.B)", "__in_state__('A.B')"),
    ("x = in(/A.B) and not in(C)", "x = __in_state__('/A.B') and not __in_state__('C')"),
    ("if in (A):\n    y = 1", "if __in_state__('A'):\n    y = 1"),
    ("a = in(\nA\n.B) or 1", "a = __in_state__('A.B'\n\n) or 1"),  # lines kept
    ("y = x in (1, 2)", "y = x in (1, 2)"),  # membership: left to the checker
    ("y = x not in (1, 2)", "y = x not in (1, 2)"),
    ("y = f(x) in (1, 2)", "y = f(x) in (1, 2)"),
    ("y = 'in(A)'", "y = 'in(A)'"),  # a string
    ("y = 1\x0c\nz = in(A)", "y = 1\x0c\nz = __in_state__('A')"),  # offsets per '\n' line
    ("y = in(A", "y = in(A"),  # unbalanced: the parser reports it
])
def test_the_in_rewrite(text: str, out: str) -> None:
    assert rewrite_in(text) == (out, None)


def test_the_in_rewrite_refuses_the_internal_name() -> None:
    assert rewrite_in("y = 1\nz = __in_state__('A')") == ("y = 1\nz = __in_state__('A')", 2)
