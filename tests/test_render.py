"""``chart show`` views (ncs_fsm/chart/render.py): the text summary, Graphviz and Mermaid all show
the states, the transitions in order with their labels, and the actions."""

from __future__ import annotations

import re

import pytest
from conftest import SHIPPED_CHARTS, load_text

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
                     "locals:", "  buf: double[k] = 1.5", "events: go", "functions:",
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
    assert lines[0] == "stateDiagram-v2"
    assert lines[1] == "  [*] --> Closed : / n = 0"
    assert "  Closed : entry: n = bump(n)" in lines
    assert "  Closed : exit: n -= 1" in lines
    assert "  Closed : on every(2, tick): n += 10" in lines
    arrows = [ln for ln in lines if "-->" in ln and "[*]" not in ln]
    assert arrows == [
        '  Closed --> Open : 1 go [u > 1.0 and law == "fast"]',
        "  Closed --> Closed : 2 [after(3, tick)] {n = 5} / n += 1; n *= 2",
        "  Open --> Closed : 1",
    ]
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
