"""Random hierarchical charts (tests/chartgen_tree.py) on the interpreted reference engine and on
the batch engine (docs/design/hierarchy.md section 13): per tick and per lane, the configuration
before and after, the ordered action labels, the fired transition labels and the outputs must be
equal. The reference engine walks the state tree at run time; the batch engine runs the chart
lowered to a flat tick program, so agreement checks the lowering and the batch compiler against an
independent implementation of the semantics. The IR-scalar path (``ncs_fsm/engine/ir_scalar.py``,
the lowered program on one lane with scalar closures) is compared too, so that a mismatch points
at the lowering (IR-scalar differs from the reference) or at the batch compiler (it agrees).
"""

from __future__ import annotations

import re
from typing import Any

import chartgen_tree
import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from statechart_helpers import (
    Step,
    Tick,
    load,
    random_lane_steps,
    run_batch,
    run_interp,
    run_lanes,
)

from ncs_fsm.engine.batch import BatchChart
from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.errors import LoadError

TICKS = 30
LANES = 4
EXAMPLES = 50


def _lane_steps(data: st.DataObject) -> list[list[Step]]:
    return random_lane_steps(data, LANES, TICKS)


def _compare(want: list[list[Tick]], got: list[list[Tick]], who: str) -> None:
    for i, (w_lane, g_lane) in enumerate(zip(want, got, strict=True)):
        for k, (w, g) in enumerate(zip(w_lane, g_lane, strict=True)):
            where = f"{who} lane {i} tick {k}"
            assert g.before == w.before, f"{where}: before {g.before!r} vs {w.before!r}"
            assert g.actions == w.actions, f"{where}: actions\n {g.actions}\n {w.actions}"
            assert g.fired == w.fired, f"{where}: fired {g.fired} vs {w.fired}"
            assert g.after == w.after, f"{where}: after {g.after!r} vs {w.after!r}"
            typed = {k: (type(v).__name__, v) for k, v in g.outputs.items()}
            assert typed == {k: (type(v).__name__, v) for k, v in w.outputs.items()}, (
                f"{where}: outputs {g.outputs} vs {w.outputs}")


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(tree=chartgen_tree.trees(), data=st.data())
def test_generated_hierarchical_charts_agree(tree: chartgen_tree.Tree, data: st.DataObject) -> None:
    """30 ticks on 4 lanes (distinct seeds, inputs and events per lane): the batch engine and
    the IR-scalar path reproduce the reference engine tick by tick."""
    text = tree.text()
    model = load(text, "gen.yaml")  # a load error here is a bug of the generator or loader
    seeds = data.draw(st.lists(st.integers(0, 2**63), min_size=LANES, max_size=LANES,
                               unique=True), label="seeds")
    lanes = _lane_steps(data)
    want = run_interp(model, lanes, seeds)
    assert all(len(lane) == TICKS for lane in want)
    _compare(want, run_batch(model, lanes, seeds), "batch")
    _compare(want, run_lanes("ir_scalar", model, lanes, seeds), "ir_scalar")


def _leaves_active(config: str | None, path: str) -> bool:
    """Whether ``path`` is active in a configuration string (a leaf in it or an ancestor of
    one)."""
    return config is not None and any(leaf == path or leaf.startswith(path + ".")
                                      for leaf in config.split(" | "))


@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(tree=chartgen_tree.trees(), data=st.data())
def test_regions_and_activity_agree_with_the_configuration(tree: chartgen_tree.Tree,
                                                           data: st.DataObject) -> None:
    """``ChartInstance.regions()``/``active()`` and ``BatchChart.regions()`` (design 12, the
    CSV's ``state.<path>`` columns) agree with each other and with the configuration, tick by
    tick: every exclusive region names its active child (None / 0 when inactive)."""
    model = load(tree.text(), "gen.yaml")
    seeds = [1, 2, 3]
    batch = BatchChart(model, 3, seeds=seeds)
    refs = [ChartInstance(model, seed=s) for s in seeds]
    owners = [""] if model.decomposition == "exclusive" else []
    owners += [s.name for s in model.states if s.decomposition == "exclusive"]
    for k in range(TICKS // 2):
        bits = [data.draw(st.integers(0, 15)) for _ in seeds]
        batch.step({f"u{j}": np.array([b >> j & 1 for b in bits], dtype=bool)
                    for j in range(3)}, {"e0": np.array([b & 8 for b in bits], dtype=bool)})
        mine = batch.regions()
        assert sorted(mine) == sorted(owners), f"tick {k}: region keys {list(mine)}"
        configs = batch.state_names()
        for i, ref in enumerate(refs):
            ref.step({f"u{j}": bool(bits[i] >> j & 1) for j in range(3)},
                     ["e0"] if bits[i] & 8 else [])
            assert ref.state == configs[i], f"tick {k} lane {i}"
            theirs = ref.regions()
            assert list(theirs) == owners, f"tick {k}: region keys {list(theirs)}"
            for owner in owners:
                kids = model.children(owner or None)
                want = next((model.state(c).short for c in kids
                             if _leaves_active(ref.state, c)), None)
                assert theirs[owner] == want, f"tick {k} lane {i} region {owner!r}"
                index = int(mine[owner][i])
                got = model.state(kids[index - 1]).short if index else None
                assert got == want, f"tick {k} lane {i} batch region {owner!r}: {index}"
            for st_ in model.states:
                assert ref.active(st_.name) == _leaves_active(ref.state, st_.name), (
                    f"tick {k} lane {i} active({st_.name})")


def test_the_generator_makes_varied_structures() -> None:
    """The trees really vary: parallel states, history of both kinds, orders, inner and super
    transitions, self-loops, in() guards, events, deep trees."""
    seen: list[chartgen_tree.Tree] = []

    @settings(max_examples=60, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(chartgen_tree.trees())
    def collect(tree: chartgen_tree.Tree) -> None:
        seen.append(tree)
    collect()
    assert len(seen) == 60
    texts = [t.text() for t in seen]

    def share(pattern: str) -> int:
        return sum(bool(re.search(pattern, t, re.MULTILINE)) for t in texts)

    def count(pred: Any) -> int:
        return sum(any(pred(n) for n in t.states) for t in seen)
    assert share(r"^decomposition: parallel$") >= 8  # parallel charts
    assert count(lambda n: n.kind == "parallel") >= 10  # parallel superstates
    assert count(lambda n: n.history == "shallow") >= 5
    assert count(lambda n: n.history == "deep") >= 5
    assert count(lambda n: n.order) >= 5
    assert count(lambda n: n.kind != "leaf" and n.inner) >= 8  # inner to descendants/history
    assert share(r"to_history: true") >= 3
    assert count(lambda n: n.kind == "leaf" and n.inner) >= 5  # inner self-loops
    assert count(lambda n: n.depth() == 3) >= 10
    assert share(r"in\(/?S\d") >= 20 and share(r"event: \"e0\"") >= 10
    assert share(r"rand\(\) < 0.5") >= 10 and share(r"at\(\d, tick\)") >= 5
    assert share(r"condition_action") >= 10 and share(r"do: ") >= 10

    def kinds(t: chartgen_tree.Tree) -> set[str]:
        out = set()
        for s in t.states:
            for tr in s.transitions:
                dst = next(n for n in t.states if n.path == tr["to"].lstrip("/"))
                if dst is s:
                    out.add("self")
                elif dst in s.proper_ancestors():
                    out.add("to ancestor")
                elif s in dst.proper_ancestors():
                    out.add("to descendant")
                elif dst.parent is not s.parent:
                    out.add("super")
        return out
    found = [kinds(t) for t in seen]
    for kind in ("self", "to ancestor", "to descendant", "super"):
        assert sum(kind in f for f in found) >= 8, kind


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(tree=chartgen_tree.trees(), data=st.data())
def test_the_loader_rejects_transitions_whose_lca_is_parallel(tree: chartgen_tree.Tree,
                                                              data: st.DataObject) -> None:
    """A transition between two regions of a parallel state, or a self-transition of a parallel
    region, is a load error naming the parallel region (design 7.4, 11)."""
    pairs = tree.parallel_pairs()
    assume(pairs)
    src, dst = data.draw(st.sampled_from(pairs), label="pair")
    text = tree.text({src.path: [{"to": "/" + dst.path, "condition": "u0"}]})
    try:
        load(text, "gen.yaml")
    except LoadError as exc:
        messages = [str(d) for d in exc.diagnostics]
    else:
        raise AssertionError(f"{src.path} -> {dst.path} loaded although its LCA is parallel")
    assert len(messages) == 1, messages
    assert "parallel" in messages[0], messages
    assert f"transitions[{len(src.transitions)}].to" in messages[0], messages
