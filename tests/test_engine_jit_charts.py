"""Charts with events, broadcasts, junction loops and super steps in compiled code, on their own
(ncs_fsm.engine.jit.chart_run), against the IR-scalar path and the batch engine, bit for bit.

Each chart is one numba compile (cached on disk by content, a chart that broadcasts too): the
conformance charts of the events, implicit events, junctions, super step and change files run
random inputs and input events on 3 lanes, and every storage key, the draw table, the outputs
and the errors must agree every tick (tests/jit_chart_helpers.py). What the suite compiles is
kept small: ``CHARTS`` (9 conformance charts covering the constructs), ``FRAMES`` (nested
broadcasts resuming in loops) and ``EXAMPLES`` (default 2; one more of the events family)
hypothesis examples per generator family, of at most ``MAX_STATES`` (4) states: about 60 s of
CPU from a cold cache (54 s measured before the third events example, about 10 s).
``NCS_FSM_JIT_CONFORMANCE=all`` runs every conformance chart of those files,
``NCS_FSM_JIT_EXAMPLES=N`` N examples per family and ``NCS_FSM_JIT_MAX_STATES`` raises the size
(bench/jit_charts.py runs them by hand and reports the count and the CPU time). The message
conformance charts are in tests/test_engine_jit_messages.py.
"""

from __future__ import annotations

import importlib
import os
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

import chartgen_change  # noqa: E402
import chartgen_events  # noqa: E402
import chartgen_junctions  # noqa: E402
import chartgen_messages  # noqa: E402
import chartgen_tree  # noqa: E402
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from jit_chart_helpers import EXAMPLES, MAX_STATES, check_compiled, seeded_steps  # noqa: E402
from statechart_helpers import Step, load, random_lane_steps  # noqa: E402
from test_statechart_messages_properties import _with_messages  # noqa: E402

from ncs_fsm.chart.model import ChartModel  # noqa: E402
from ncs_fsm.diagram.build import build  # noqa: E402
from ncs_fsm.diagram.file import load_diagram_spec  # noqa: E402
from ncs_fsm.diagram.schedule import run  # noqa: E402
from ncs_fsm.engine.jit.chart_run import run_chart  # noqa: E402
from ncs_fsm.errors import LoadError  # noqa: E402

FILES = ("test_statechart_events_conformance", "test_statechart_events_conformance_implicit",
         "test_statechart_events_conformance_more", "test_statechart_junctions_conformance",
         "test_statechart_superstep_conformance", "test_statechart_events_regressions",
         "test_statechart_change_conformance")
# one of each construct: directed and undirected broadcasts, early return, owned and output
# events, implicit enter/exit/change, event temporal logic, junction loops and backtracking,
# super step, the broadcast re-entry guard
CHARTS = (("test_statechart_events_conformance", "V01"),
          ("test_statechart_events_conformance", "V05"),
          ("test_statechart_events_conformance_implicit", "V02"),
          ("test_statechart_events_conformance_implicit", "V17"),
          ("test_statechart_events_conformance_more", "REENTER_TWICE"),
          ("test_statechart_junctions_conformance", "V29"),
          ("test_statechart_junctions_conformance", "BOUND"),
          ("test_statechart_superstep_conformance", "V32"),
          ("test_statechart_events_regressions", "ABANDON"))
LANES, TICKS = 3, 14


def _all_charts() -> list[tuple[str, str]]:
    out = []
    for f in FILES:
        mod = importlib.import_module(f)
        out += [(f, k) for k, v in vars(mod).items()
                if isinstance(v, str) and v.lstrip().startswith("chart:")]
    return out


@pytest.mark.parametrize("file, name", _all_charts() if os.environ.get("NCS_FSM_JIT_CONFORMANCE")
                         == "all" else CHARTS)
def test_conformance_chart_compiled_equals_ir_scalar_and_batch(file: str, name: str) -> None:
    """Random inputs and events on 3 lanes, 14 ticks: the compiled chart holds what the
    IR-scalar path holds after every tick (every key, the draws), with the batch engine's
    outputs and errors."""
    model = load(getattr(importlib.import_module(file), name))
    check_compiled(model, seeded_steps(model, 7, LANES, TICKS), [1, 2, 3])


def test_limits_reached_in_compiled_code_are_the_batch_engine_errors() -> None:
    """max_broadcast_depth (a self-send without end), super_step.max_iterations (on_limit
    error) and max_junction_segments stop the lane in compiled code at the tick every engine
    stops; the message is the batch engine's."""
    free = load("chart: free\nsample_time: 1\nevents: {go: {scope: input}, L: {scope: local}}\n"
                "data: {n: {scope: output, type: int}}\ndefault: A\nstates:\n"
                "  A:\n    on:\n      - {when: go, do: send(L)}\n"
                "      - {when: L, do: 'n = n + 1; send(L)'}\n")
    steps = [Step(), Step(), Step((), ("go",))]
    run = check_compiled(free, [steps, steps[:2] + [Step()]], [1, 2])
    assert run.faults.tolist() == [2, -1] and run.error is not None
    assert "max_broadcast_depth" in run.error
    loop = load("chart: loop\nsample_time: 1\nsuper_step: {max_iterations: 3, on_limit: error}\n"
                "data: {c: {scope: input, type: bool}}\ndefault: A\nstates:\n"
                "  A: {transitions: [{to: B, condition: c}]}\n"
                "  B: {transitions: [{to: A, condition: c}]}\n")
    on, off = Step({"c": True}), Step({"c": False})
    run = check_compiled(loop, [[off, off, on, off], [off, off, off, off]], [1, 2])
    assert run.faults.tolist() == [2, -1] and run.error is not None
    assert "super_step.max_iterations" in run.error


def test_output_and_input_events_in_a_compiled_diagram(tmp_path: Path) -> None:
    """V16 of test_statechart_events_conformance_implicit.py compiled: chart S's output event
    ``done`` (its sends per tick, an int port) wired to chart R's input event ``done`` (present
    where not 0); the compiled diagram equals the batch one."""
    from test_statechart_events_conformance_implicit import RECEIVER, SENDER

    (tmp_path / "s.yaml").write_text(SENDER, encoding="utf-8")
    (tmp_path / "r.yaml").write_text(RECEIVER.replace("{v: {scope: output, type: int}}",
                                                      "{v: {scope: output, type: double}}"),
                                     encoding="utf-8")
    (tmp_path / "d.yaml").write_text(
        "diagram: events\nbase_step: 1.0\nhorizon: 5.0\nblocks:\n"
        "  go: {type: step, time: 2.0, initial: 0.0, final: 1.0}\n"
        "  s: {type: chart, file: s.yaml, sample_time: 1.0}\n"
        "  r: {type: chart, file: r.yaml, sample_time: 1.0}\n"
        "wires:\n  - go.out -> s.go\n  - s.done -> r.done\nlog:\n  v: r.v\n  done: s.done\n",
        encoding="utf-8")
    spec = load_diagram_spec(str(tmp_path / "d.yaml"))
    got = run(build(spec, engine="compiled"), [1, 2], keep=2)
    want = run(build(spec, engine="batch"), [1, 2], keep=2)
    for k in ("v", "done"):
        assert np.array_equal(got.logs[k], want.logs[k]), k
    assert got.logs["done"][0].tolist() == [0, 0, 1, 0, 0]
    assert got.logs["v"][0].tolist() == [0, 0, 1, 1, 1]


BROADCASTER = ("chart: bc\nsample_time: 1\ndecomposition: parallel\n"
               "events: {go: {scope: input}, E: {scope: local}}\n"
               "data: {n: {scope: output, type: double}}\nstates:\n"
               "  R1: {on: [{when: go, do: send(E)}]}\n  R2: {on: [{when: E, do: n = n + 1}]}\n")
BROADCAST_DIAGRAM = ("diagram: bcd\nbase_step: 1.0\nhorizon: 6.0\nblocks:\n"
                     "  go: {type: step, time: 2.0, initial: 0.0, final: 1.0}\n"
                     "  c: {type: chart, file: c.yaml, sample_time: 1.0}\n"
                     "wires:\n  - go.out -> c.go\nlog:\n  n: c.n\n")


def test_a_broadcasting_chart_is_cached_and_a_new_process_loads_it(tmp_path: Path) -> None:
    """A chart that broadcasts (one send(E) per tick where go is present) in a compiled diagram
    equals the batch engine, and its code is cached like any other: a second process with the
    same cache loads the lane function's machine code (a numba cache hit; no compile of it nor
    of the chart's module, which holds the broadcast helper), gets the same values, and engine
    auto takes the compiled engine there. The broadcast helper runs nested broadcasts on a
    stack of frames, not by recursion (codegen_broadcast): numba crashes loading recursive
    code, or a cached caller of it, from its cache
    (https://github.com/numba/numba/issues/6061). Compiles the lane function and the chart
    module of this one small chart (about 3 s of CPU, once per cache); the second process
    imports and loads."""
    import json
    import subprocess
    import sys

    from ncs_fsm.blocks.base import RunContext
    from ncs_fsm.engine.jit.cache import cache_dir
    from ncs_fsm.engine.jit.run import _source

    (tmp_path / "c.yaml").write_text(BROADCASTER, encoding="utf-8")
    (tmp_path / "d.yaml").write_text(BROADCAST_DIAGRAM, encoding="utf-8")
    spec = load_diagram_spec(str(tmp_path / "d.yaml"))
    diagram = build(spec, engine="compiled")
    text, ks, _, _ = _source(diagram, RunContext(1.0, 2, (1, 2), diagram.ticks), True, ())
    text += "".join(m.text for m in ks.charts.values())  # (the chart's module, by default)
    assert re.search(r"def \w+__bc\d+\(", text) and "frames(" in text
    assert '"cache": False' not in text
    got = run(build(spec, engine="compiled"), [1, 2], keep=2)
    assert got.logs["n"][0].tolist() == [0, 0, 1, 2, 3, 4]
    assert np.array_equal(got.logs["n"], run(build(spec, engine="batch"), [1, 2], keep=2).logs["n"])
    code = ("import json, sys\nfrom ncs_fsm.diagram.file import load_diagram_spec\n"
            "from ncs_fsm.diagram.build import build\nfrom ncs_fsm.diagram.schedule import run\n"
            "from ncs_fsm.engine.jit import cache\nfrom ncs_fsm.engine.jit.run import STATS\n"
            "r = run(build(load_diagram_spec(sys.argv[1]), engine='auto'), [1, 2], keep=2)\n"
            "st = [getattr(m, f).stats for m in cache._LOADED.values()\n"
            "      for f in ('run_lanes', 'tick') if hasattr(m, f)]\n"
            "lanes = sum(hasattr(m, 'run_lanes') for m in cache._LOADED.values())\n"
            "print(json.dumps({'engine': STATS.last, 'n': r.logs['n'].tolist(), 'lanes': lanes,\n"
            "    'hits': sum(sum(s.cache_hits.values()) for s in st),\n"
            "    'misses': sum(sum(s.cache_misses.values()) for s in st)}))\n")
    env = {**os.environ, "NCS_FSM_CACHE_DIR": str(cache_dir())}
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "d.yaml")], env=env,
                         capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    second = json.loads(out.stdout.strip().splitlines()[-1])
    assert second["engine"] == "compiled", second
    assert second["lanes"] == 1 and second["hits"] >= 1 and second["misses"] == 0, second
    assert second["n"] == got.logs["n"].tolist()


# Nested broadcasts that resume inside a junction loop (its rounds) inside a parallel state's
# re-entry guard (its starting value), with a draw in each: B's entry sends E; in that dispatch
# B's transition on E searches the loop again and re-enters B, whose entry sends again (d counts
# the nesting; the early return after each send skips d -= 1 once B was left).
FRAMES = """\
chart: frames
sample_time: 1
events: {go: {scope: input}, E: {scope: local}}
data:
  c: {scope: input, type: bool}
  n: {scope: output, type: int}
  d: {scope: local, type: int}
  x: {scope: output, type: double}
default: P
states:
  P:
    decomposition: parallel
    states:
      R1:
        order: 1
        default: A
        junctions:
          j0:
            - {to: j0, condition: n < 9, condition_action: n += 1}
            - {to: B}
        states:
          A:
            transitions: [{to: j0, event: go}]
          B:
            entry: "d += 1\\nx = x + uniform(0.0, 1.0)\\nif d < 4:\\n    send(E)\\nd -= 1"
            transitions:
              - {to: j0, event: E, condition: d < 3}
              - {to: A, condition: c, action: n = n % 7}
      R2:
        order: 2
        default: S
        states:
          S:
            on: [{when: E, do: n = n + 1}]
            transitions: [{to: T, event: E, condition: n % 3 == 0}]
          T:
            entry: x = x * 0.5
            transitions: [{to: S, event: go}]
"""


def test_nested_broadcasts_resume_their_loops_in_compiled_code() -> None:
    """FRAMES compiled (one numba compile, a few s of CPU) equals the IR-scalar path and the
    batch engine every tick, key by key, draws included; the broadcast helper's frames hold the
    running event, the junction loop's rounds and the re-entry guard's starting value (the
    generated source saves all three), and broadcasts nest three deep in one tick."""
    from ncs_fsm.engine.jit.chart_run import chart_source

    model = load(FRAMES)
    text = chart_source(model)[0]
    assert "frames(16, 4)" in text and "xs[xp, 3] = " in text
    run_ = check_compiled(model, seeded_steps(model, 7, LANES, TICKS), [1, 2, 3])
    assert run_.value("::__broadcasts").max() == 3 and run_.error is None
    assert run_.value("d").max() == 3


def test_harness_inputs_and_unknown_names() -> None:
    model = load("chart: h\nsample_time: 1\ndata:\n  u: {scope: input, type: double}\n"
                 "  y: {scope: output, type: double}\ndefault: A\nstates:\n"
                 "  A: {during: y = y + u}\n")
    r = run_chart(model, 4, 2, inputs={"u": np.array([1.0, 2.0, 3.0, 4.0])})
    assert r.value("y").tolist() == [[0.0, 2.0, 5.0, 9.0]] * 2
    with pytest.raises(ValueError, match="no input"):
        run_chart(model, 2, inputs={"v": np.zeros(2)})


# ---------------------------------------------------------- hypothesis generators vs compiled
_SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _small(model: ChartModel) -> ChartModel:
    """Only charts of at most ``MAX_STATES`` states (compile time grows with the code)."""
    assume(len(model.states) <= MAX_STATES)
    return model


def _seeds(data: st.DataObject) -> list[int]:
    return data.draw(st.lists(st.integers(0, 2**63), min_size=3, max_size=3, unique=True),
                     label="seeds")


@_SETTINGS
@given(tree=chartgen_tree.trees(), data=st.data())
def test_generated_hierarchical_charts_compiled(tree: chartgen_tree.Tree,
                                                data: st.DataObject) -> None:
    """tests/chartgen_tree.py charts (hierarchy, history, parallel states, e0): 16 ticks."""
    model = _small(load(tree.text(), "gen.yaml"))
    check_compiled(model, random_lane_steps(data, 3, 16), _seeds(data))


@settings(_SETTINGS, max_examples=EXAMPLES + 1)  # one more: the broadcast helper (send)
@given(tree=chartgen_events.trees(), data=st.data())
def test_generated_charts_with_events_compiled(tree: chartgen_events.EvTree,
                                               data: st.DataObject) -> None:
    """tests/chartgen_events.py charts (local events, send, implicit events, super steps, free
    charts that reach max_broadcast_depth): 16 ticks, errors included."""
    try:
        model = load(tree.text(), "gen.yaml")
    except LoadError as exc:  # the static work bound refuses it (as in its property test)
        assume("limit max_tick_operations" not in str(exc))
        raise
    check_compiled(_small(model), random_lane_steps(data, 3, 16), _seeds(data))


@_SETTINGS
@given(tree=chartgen_junctions.trees(), data=st.data())
def test_generated_charts_with_junctions_compiled(tree: chartgen_junctions.JTree,
                                                  data: st.DataObject) -> None:
    """tests/chartgen_junctions.py charts (junction trees and loops): 16 ticks."""
    model = _small(load(tree.text(), "gen.yaml"))
    check_compiled(model, random_lane_steps(data, 3, 16), _seeds(data))


@_SETTINGS
@given(tree=chartgen_change.trees(), data=st.data())
def test_generated_charts_with_change_operators_compiled(tree: chartgen_change.ChangeTree,
                                                         data: st.DataObject) -> None:
    """tests/chartgen_change.py charts (hasChanged*, duration, change(x)): 16 ticks."""
    model = _small(load(tree.text(), "gen.yaml"))
    check_compiled(model, random_lane_steps(data, 3, 16), _seeds(data))


@_SETTINGS
@given(chart=chartgen_messages.charts(), data=st.data())
def test_generated_charts_with_messages_compiled(chart: chartgen_messages.MsgChart,
                                                 data: st.DataObject) -> None:
    """tests/chartgen_messages.py charts (every queue kind, send, receive, forward, discard,
    triggers, drops) with random input messages: 16 ticks, every key and the queues."""
    model = _small(load(chart.text, "gen.yaml"))
    lanes = _with_messages(data, random_lane_steps(data, 3, 16))
    check_compiled(model, lanes, _seeds(data))
