"""``chart show`` views (ncs_fsm/chart/render.py): the text summary, Graphviz and Mermaid all show
the states, the transitions in order with their labels, and the actions."""

from __future__ import annotations

import re

import pytest
from conftest import CHARTS_DIR, SHIPPED_CHARTS, load_text

from ncs_fsm.chart import render
from ncs_fsm.chart.loader import load_chart
from ncs_fsm.chart.model import ChartModel

GATE = """\
chart: gate
description: opens on demand
sample_time: 0.5
events: [go]
data:
  u:   {scope: input, type: double}
  pk:  {scope: input, type: packet}
  n:   {scope: output, type: int}
  law: {scope: parameter, type: enum, values: [fast, slow], initial: slow}
  k:   {scope: parameter, type: int, initial: 4}
  buf: {scope: local, type: double, size: k, initial: 1.5}
functions:
  bump:
    inputs: {x: int}
    outputs: {r: int}
    body: r = x + 1
  reset_all:
    body: n = 0
default:
  to: Closed
  action: n = 0
states:
  Closed:
    entry: n = bump(n)
    during: |
      n += 1
      n += 2
      n += 3
      n += 4
    exit: n -= 1
    on:
      - when: every(2, tick)
        do: n += 10
    transitions:
      - to: Open
        event: go
        condition: u > 1.0 and law == "fast"
      - to: Closed
        condition: after(3, tick)
        condition_action: n = 5
        action: |
          n += 1
          n *= 2
  Open:
    transitions:
      - to: Closed
"""


@pytest.fixture(scope="module")
def gate() -> ChartModel:
    return load_text(GATE)


def test_summary_lists_data_functions_states_and_transitions(gate: ChartModel) -> None:
    text = render.summary(gate)
    lines = text.splitlines()
    assert lines[0] == "chart gate (x.yaml), sample time 0.5 s"
    assert lines[1] == "  opens on demand"
    for expected in ("inputs:", "  u: double = 0.0", "  pk: packet", "outputs:", "  n: int = 0",
                     "parameters:", "  law: enum(fast, slow) = slow", "  k: int = 4",
                     "locals:", "  buf: double[k] = 1.5", "events: go (input)", "functions:",
                     "  r = bump(x)", "  reset_all()", "states:",
                     "  Closed (default, action: n = 0)", "    entry: n = bump(n)",
                     "    exit: n -= 1", "    on every(2, tick): n += 10", "  Open",
                     "    [0] -> Closed"):
        assert expected in lines, expected
    # the scopes come in this order, each once
    heads = [ln for ln in lines if ln.endswith(":") and not ln.startswith(" ")]
    assert heads == ["inputs:", "outputs:", "parameters:", "locals:", "functions:", "states:"]
    # long actions are cut after three statements
    assert "    during: n += 1; n += 2; n += 3; ..." in lines
    # transitions in evaluation order, with event, condition, condition action and action
    closed = lines.index("  Closed (default, action: n = 0)")
    trs = [ln for ln in lines[closed:lines.index("  Open")] if ln.startswith("    [")]
    assert trs == ['    [0] -> Open go [u > 1.0 and law == "fast"]',
                   "    [1] -> Closed [after(3, tick)] {n = 5} / n += 1; n *= 2"]


def _unescaped_quotes(line: str) -> int:
    return len(re.findall(r'(?<!\\)"', line.replace("\\\\", "")))


def test_dot_is_a_digraph_with_every_state_and_transition(gate: ChartModel) -> None:
    text = render.dot(gate)
    lines = text.splitlines()
    assert lines[0] == 'digraph "gate" {' and lines[-1] == "}"
    assert lines[2:4] == ['  label="events: go (input)";', "  labelloc=t;"]
    assert all(_unescaped_quotes(ln) % 2 == 0 for ln in lines), "a quote is not escaped"
    nodes = dict(re.findall(r'^  "(\w+)" \[label="(.*)"\];$', text, re.MULTILINE))
    assert set(nodes) == {"Closed", "Open"}
    assert nodes["Closed"].split("\\n") == [
        "Closed", "entry: n = bump(n)", "during: n += 1; n += 2; n += 3; ...", "exit: n -= 1",
        "on every(2, tick): n += 10"]
    assert nodes["Open"] == "Open"
    assert '  __start -> "Closed" [label="/ n = 0"];' in lines
    edges = re.findall(r'^  "(\w+)" -> "(\w+)" \[label="(.*)"\];$', text, re.MULTILINE)
    assert edges == [
        ("Closed", "Open", '1: go [u > 1.0 and law == \\"fast\\"]'),
        ("Closed", "Closed", "2: [after(3, tick)] {n = 5} / n += 1; n *= 2"),
        ("Open", "Closed", "1:"),
    ]


def test_mermaid_state_diagram(gate: ChartModel) -> None:
    lines = render.mermaid(gate).splitlines()
    # front matter: the title above the diagram names the declared events
    assert lines[:3] == ["---", 'title: "events: go (input)"', "---"]
    lines = lines[3:]
    assert lines[0] == "stateDiagram-v2"
    assert lines[1] == "  [*] --> Closed : / n = 0"
    assert "  Closed : entry: n = bump(n)" in lines
    assert "  Closed : exit: n -= 1" in lines
    assert "  Closed : on every(2, tick): n += 10" in lines
    arrows = [ln for ln in lines if "-->" in ln and "[*]" not in ln]
    assert arrows == [
        '  Closed --> Open : 1 go [u > 1.0 and law == "fast"]',
        "  Closed --> Closed : 2 [after(3, tick)] {n = 5} / n += 1#59; n *= 2",
        "  Open --> Closed : 1",
    ]
    # a bare ';' ends a Mermaid statement (it drew a bogus state 'n *= 2'): always escaped
    assert not any(";" in ln.replace("#59;", "") for ln in lines)
    for ln in lines[1:]:  # every line is a transition or a state description
        assert re.match(r"^  (\[\*\]|\w+) (-->|:) ", ln), ln


def test_a_chart_without_default_action_or_transitions() -> None:
    m = load_text("chart: one\nsample_time: 1\ndefault: Only\nstates:\n  Only:\n"
                  "    during: pass\n")
    assert render.summary(m).splitlines()[-2:] == ["  Only (default)", "    during: pass"]
    assert '  __start -> "Only";' in render.dot(m).splitlines()
    assert render.mermaid(m).splitlines() == ["stateDiagram-v2", "  [*] --> Only",
                                              "  Only : during: pass"]


@pytest.mark.parametrize("path", SHIPPED_CHARTS, ids=lambda p: p.name)
def test_shipped_charts_render(path: object) -> None:
    m = load_chart(str(path))
    text, dot, mer = render.summary(m), render.dot(m), render.mermaid(m)
    for s in m.states:
        assert f"  {s.name}" in text and f'"{s.name}"' in dot and f" {s.name} " in mer + " "
        for kind in ("entry", "during", "exit"):
            block = getattr(s, kind)
            if block is not None:
                first = block.source.strip().splitlines()[0].strip()
                assert f"{kind}: {first}" in text and f"{kind}: {first}" in mer
        for o in s.on:
            assert f"on {o.text}" in text
    for f in m.functions:
        assert f"{f.name}({', '.join(f.inputs)})" in text
    for d in m.data:
        assert f"  {d.name}: " in text


# ------------------------------------------------------------ hierarchical charts
# The views of docs/design/hierarchy.md, section 12: the tree in text, nested Mermaid blocks with
# `--` between parallel regions, Graphviz clusters (dashed for parallel children) with anchors.

NESTED = """\
chart: nested
sample_time: 1.0
data:
  c: {scope: input, type: bool}
  n: {scope: output, type: int}
default: P
states:
  P:
    history: shallow
    default:
      to: A
      action: n = 0
    entry: n += 1
    inner:
      - to: B
        condition: c
      - to_history: true
        condition: n > 5
    transitions:
      - to: Q.R2
        condition: after(3, tick)
    states:
      A:
        transitions:
          - to: B
            condition: c
      B:
        during: n += 2
        transitions:
          - to: /P_A
  Q:
    decomposition: parallel
    transitions:
      - to: P.B
        condition: n > 9
        action: n = 1
    states:
      R1:
        order: 2
        default: X
        states:
          X: {}
      R2:
        order: 1
        entry: pass
  P_A:
    transitions:
      - to: P
"""


@pytest.fixture(scope="module")
def nested() -> ChartModel:
    return load_text(NESTED)


def test_text_shows_the_tree(nested: ChartModel) -> None:
    lines = render.summary(nested).splitlines()
    assert lines[lines.index("states (exclusive):"):] == [
        "states (exclusive):",
        "  P (default) [history: shallow] (exclusive, default A / n = 0)",
        "    entry: n += 1",
        "    [0] -> Q.R2 [after(3, tick)]",
        "    [i0] => P.B [c]",
        "    [i1] => (history) [n > 5]",
        "    A (default)",
        "      [0] -> P.B [c]",
        "    B",
        "      during: n += 2",
        "      [0] -> P_A",
        "  Q (parallel)",
        "    [0] -> P.B [n > 9] / n = 1",
        "    R2 (1)",  # execution order, not file order
        "      entry: pass",
        "    R1 (2) (exclusive, default X)",
        "      X (default)",
        "  P_A",
        "    [0] -> P",
    ]


def _blocks(lines: list[str]) -> dict[str, list[str]]:
    """Mermaid composite states: id -> the lines directly inside its block."""
    stack: list[str] = []
    out: dict[str, list[str]] = {}
    for ln in lines:
        s = ln.strip()
        m = re.match(r'^state "[^"]*" as (\w+) \{$', s)
        if stack and not m and s != "}":
            out[stack[-1]].append(s)
        if m:
            if stack:
                out[stack[-1]].append(s)
            stack.append(m[1])
            out[m[1]] = []
        elif s == "}":
            stack.pop()
    assert not stack, "unbalanced braces"
    return out


def test_mermaid_nests_states_and_separates_parallel_regions(nested: ChartModel) -> None:
    lines = render.mermaid(nested).splitlines()
    assert lines[:2] == ["stateDiagram-v2", "  [*] --> P"]
    ids = re.findall(r'state "[^"]*" as (\w+)', "\n".join(lines))
    assert len(ids) == len(set(ids)) == len(nested.states)  # one unique id per state
    assert {"P_A", "P_A_2"} <= set(ids)  # P.A and the top-level P_A do not collide
    blocks = _blocks(lines)
    assert set(blocks) == {"P", "Q", "Q_R1"}
    assert blocks["P"][0] == "[*] --> P_A : / n = 0"  # P's own default, with its action
    assert "P_A --> P_B : 1 [c]" in blocks["P"]  # drawn inside the block of its LCA
    assert blocks["Q"].count("--") == 1  # between the two regions, in execution order
    sep = blocks["Q"].index("--")
    assert blocks["Q"][sep - 2].startswith('state "R2 (1)" as Q_R2')
    assert blocks["Q"][sep + 1] == 'state "R1 (2)" as Q_R1 {'
    text = "\n".join(lines)
    assert "  note right of P\n    history (shallow)\n    entry: n += 1\n" \
           "    inner 1: => P.B [c]\n    inner 2: => (history) [n > 5]\n  end note" in text
    # Mermaid cannot draw an arrow into a composite's block from outside it: the arrow joins
    # the states visible at the level of the transition's LCA, the label names the real ends
    for arrow in ("  P --> Q : 1 [after(3, tick)] (to Q.R2)", "  P --> P_A_2 : 1 (from P.B)",
                  "  Q --> P : 1 [n > 9] / n = 1 (to P.B)", "  P_A_2 --> P : 1"):
        assert arrow in lines


def test_mermaid_of_a_parallel_chart_wraps_the_regions() -> None:
    m = load_chart(str(CHARTS_DIR / "examples" / "outage_link.yaml"))
    lines = render.mermaid(m).splitlines()
    assert lines[1] == '  state "outage_link (parallel)" as chart {'
    blocks = _blocks(lines)
    assert blocks["chart"].count("--") == 1 and "[*] --> Outage_Up" in blocks["Outage"]


def test_dot_draws_clusters_anchors_history_and_inner_transitions(nested: ChartModel) -> None:
    text = render.dot(nested)
    lines = text.splitlines()
    assert lines[0] == 'digraph "nested" {' and lines[-1] == "}" and "  compound=true;" in lines
    assert text.count("{") == text.count("}")
    assert all(_unescaped_quotes(ln) % 2 == 0 for ln in lines)
    clusters = re.findall(r'subgraph "cluster_([\w.]+)" \{', text)
    assert clusters == ["P", "Q", "Q.R1"]  # one per superstate, nested in the tree's order
    assert '    label="P [history: shallow]\\nentry: n += 1";' in lines
    assert '    "P.__H" [shape=circle, label="H"];' in lines
    assert '    "P.__start" -> "P.A" [label="/ n = 0"];' in lines
    assert '      label="R1 (2)";' in lines and "      style=dashed;" in lines  # parallel child
    assert '    "Q.R2" [label="R2 (1)\\nentry: pass", style="rounded,dashed"];' in lines
    for edge in ('  __start -> "P" [lhead="cluster_P"];',
                 '  "P" -> "Q.R2" [label="1: [after(3, tick)]", ltail="cluster_P"];',
                 '  "P" -> "P.B" [label="i1: [c]", style=dashed];',
                 '  "P" -> "P.__H" [label="i2: [n > 5]", style=dashed];',
                 '  "Q" -> "P.B" [label="1: [n > 9] / n = 1", ltail="cluster_Q"];',
                 '  "P_A" -> "P" [label="1:", lhead="cluster_P"];'):
        assert edge in lines, edge


@pytest.mark.parametrize("name", ["arq_link", "outage_link"])
def test_the_examples_render(name: str) -> None:
    m = load_chart(str(CHARTS_DIR / "examples" / f"{name}.yaml"))
    text, dot, mer = render.summary(m), render.dot(m), render.mermaid(m)
    for s in m.states:
        assert f" {s.short}" in text and f'"{s.name}"' in dot
        assert re.search(rf'state "{s.short}( \(\d\))?" as {s.name.replace(".", "_")}\b', mer)
        for tr in s.transitions:
            assert f"-> {tr.target}" in text
    # ";" ends a Mermaid statement: multi-statement actions are written with the entity #59;
    assert all(";" not in ln.replace("#59;", "") for ln in mer.splitlines())
    if name == "arq_link":
        assert ("    Connected_Sending : entry: if pending_try:#59; pending_try = False#59; "
                "tries += 1#59; ...") in mer.splitlines()


def test_a_leaf_inner_self_loop_in_a_flat_chart() -> None:
    m = load_text("chart: loop\nsample_time: 1\ndata:\n  n: {scope: output, type: int}\n"
                  "default: A\nstates:\n  A:\n    inner:\n      - to: A\n"
                  "        condition: n < 3\n        action: n += 1\n")
    assert not m.hierarchical
    assert render.summary(m).splitlines()[-1] == "    [i0] => A [n < 3] / n += 1"
    note = "  note right of A : inner 1: => A [n < 3] / n += 1"
    assert render.mermaid(m).splitlines()[-1] == note
    assert '  "A" -> "A" [label="i1: [n < 3] / n += 1", style=dashed];' in render.dot(m)


def test_dot_does_not_clip_at_a_cluster_holding_the_other_end() -> None:
    m = load_text("chart: up\nsample_time: 1\ndefault: P\nstates:\n  P:\n    default: A\n"
                  "    transitions:\n      - to: P.B\n    states:\n      A: {}\n      B:\n"
                  "        transitions:\n          - to: P\n")
    lines = render.dot(m).splitlines()
    assert '  "P" -> "P.B" [label="1:"];' in lines  # no ltail: P.B is inside P's cluster
    assert '  "P.B" -> "P" [label="1:"];' in lines  # no lhead either


# ------------------------------------------------------------------ events (issue #13)
# Stateflow: "Synchronize Model Components by Broadcasting Events"
# (https://uk.mathworks.com/help/stateflow/ug/how-events-work-in-stateflow-charts.html): events
# have a scope; send (https://uk.mathworks.com/help/stateflow/ref/send.html) is action text.
EVENTS = """\
chart: sig
sample_time: 1
events:
  go: {scope: input}
  F: {scope: local, description: "a \\"quoted\\" one"}
data:
  x: {scope: output, type: int}
default: A
states:
  A:
    on:
      - when: go
        do: |
          send(F)
          x += 1
      - when: every(2, F)
        do: send(F, B)
    transitions:
      - to: C
        event: F
      - to: B
        event: after(2, go)
        condition_action: |
          send(F, B)
          x = 2
  B: {}
  C:
    entry: send(F)
"""


@pytest.fixture(scope="module")
def events_chart() -> ChartModel:
    return load_text(EVENTS)


def test_summary_lists_events_with_their_scope_and_on_event_items(
        events_chart: ChartModel) -> None:
    lines = render.summary(events_chart).splitlines()
    assert "events: go (input), F (local)" in lines
    for expected in ("    on go: send(F); x += 1", "    on every(2, F): send(F, B)",
                     "    [0] -> C F", "    [1] -> B go [after(2, go)] {send(F, B); x = 2}",
                     "    entry: send(F)"):
        assert expected in lines, expected


def test_a_chart_without_events_shows_no_events_line() -> None:
    m = load_text("chart: one\nsample_time: 1\ndefault: Only\nstates:\n  Only: {}\n")
    assert not any(ln.startswith("events") for ln in render.summary(m).splitlines())
    assert "label=" not in render.dot(m).split("__start")[0]
    assert render.mermaid(m).splitlines()[0] == "stateDiagram-v2"


def test_mermaid_shows_events_in_the_title_and_escapes_sends(events_chart: ChartModel) -> None:
    lines = render.mermaid(events_chart).splitlines()
    assert lines[:4] == ["---", 'title: "events: go (input), F (local)"', "---",
                         "stateDiagram-v2"]
    assert "  A : on go: send(F)#59; x += 1" in lines
    assert "  A --> B : 2 go [after(2, go)] {send(F, B)#59; x = 2}" in lines
    assert "  C : entry: send(F)" in lines
    assert not any(";" in ln.replace("#59;", "") for ln in lines)


def test_dot_shows_events_in_the_graph_label_and_sends_on_edges(events_chart: ChartModel) -> None:
    lines = render.dot(events_chart).splitlines()
    assert '  label="events: go (input), F (local)";' in lines and "  labelloc=t;" in lines
    assert all(_unescaped_quotes(ln) % 2 == 0 for ln in lines)
    nodes = dict(re.findall(r'^  "(\w+)" \[label="(.*)"\];$', "\n".join(lines), re.MULTILINE))
    assert nodes["A"].split("\\n") == ["A", "on go: send(F); x += 1",
                                       "on every(2, F): send(F, B)"]
    assert '  "A" -> "B" [label="2: go [after(2, go)] {send(F, B); x = 2}"];' in lines


def test_a_hierarchical_chart_shows_its_events_in_every_view() -> None:
    m = load_text("chart: h\nsample_time: 1\nevents: {E: {scope: local}}\n"
                  "decomposition: parallel\nstates:\n  P:\n    on:\n      - when: E\n"
                  "        do: pass\n  Q:\n    during: send(E, P)\n")
    assert m.hierarchical
    text = [ln.strip() for ln in render.summary(m).splitlines()]
    assert "events: E (local)" in text and "on E: pass" in text and "during: send(E, P)" in text
    mer = render.mermaid(m).splitlines()
    assert mer[:4] == ["---", 'title: "events: E (local)"', "---", "stateDiagram-v2"]
    assert "    Q : during: send(E, P)" in mer and "    P : on E: pass" in mer
    assert '  label="events: E (local)";' in render.dot(m).splitlines()
