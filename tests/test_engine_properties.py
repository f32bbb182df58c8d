"""Random chart structures (tests/chartgen.py) run in both engines: lane i of the batch engine
must equal an interpreted ChartInstance with lane i's parameters, seed, inputs and events, in
every output and local, bit for bit and dtype for dtype, and in the active state, at every tick;
a run-time error must stop both engines at the same tick with the same message (the batch
engine adds the lane)."""

from __future__ import annotations

import re
from typing import Any

import chartgen
import numpy as np
from equivalence import assert_lane, lane_params, lane_value
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ncs_fsm.chart.loader import load_chart_text
from ncs_fsm.chart.model import ChartModel
from ncs_fsm.engine.batch import BatchChart
from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.engine.interp import ChartRuntimeError

TICKS = 20
EXAMPLES = 80  # about 15 s on one free core
X = st.one_of(st.floats(-4.0, 4.0), st.sampled_from([0.0, -0.0, 1.0, 0.5, float("inf")]))
LANE = re.compile(r" in lane \d+")


def run_lanes(model: ChartModel, params: dict[str, Any], seeds: list[int],
              inputs: list[dict[str, Any]], events: list[np.ndarray],
              compact_lanes: int | None) -> tuple[int, str | None]:
    """Both engines side by side; returns the ticks run and the error that stopped them."""
    lanes = len(seeds)
    batch = BatchChart(model, lanes, params, seeds, compact_lanes=compact_lanes)
    refs = [ChartInstance(model, lane_params(params, i), seed=seeds[i]) for i in range(lanes)]
    data = [d.name for d in model.data if d.scope in ("output", "local")]
    for k, (inp, ev) in enumerate(zip(inputs, events, strict=True)):
        try:
            batch.step(inp, {"go": ev})
            mine: str | None = None
        except ChartRuntimeError as exc:
            mine = str(exc)
        theirs = {}
        for i, ref in enumerate(refs):
            try:
                ref.step({n: lane_value(model, n, v, i) for n, v in inp.items()},
                         ["go"] if ev[i] else [])
            except ChartRuntimeError as exc:
                theirs[i] = str(exc)
        if mine is not None or theirs:
            assert mine is not None, f"tick {k}: only the interpreted engine failed: {theirs}"
            assert theirs, f"tick {k}: only the batch engine failed: {mine}"
            assert LANE.sub("", mine) in theirs.values(), (k, mine, theirs)
            return k, mine
        for name in data:
            got = batch.get(name)
            for i, ref in enumerate(refs):
                assert_lane(got, ref.get(name), i, f"tick {k} lane {i} {name}")
        assert batch.state_names() == [r.state for r in refs], f"tick {k}: states differ"
    return len(inputs), None


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(text=chartgen.charts(), data=st.data())
def test_generated_charts_agree_lane_by_lane(text: str, data: st.DataObject) -> None:
    model = load_chart_text(text, "gen.yaml")  # a load error here is a bug of chartgen
    lanes = data.draw(st.integers(2, 4), label="lanes")

    def per_lane(s: st.SearchStrategy[Any]) -> list[Any]:
        return list(data.draw(st.lists(s, min_size=lanes, max_size=lanes)))
    # parameters that differ between lanes take the batch engine's per-lane paths
    params: dict[str, Any] = {"gd": per_lane(st.sampled_from([0.05, 0.15, 0.2, 0.33, 0.5, 1.0])),
                              "gi": per_lane(st.sampled_from([1, 2, 3])),
                              "gb": per_lane(st.booleans()),
                              "mode": per_lane(st.sampled_from(["lo", "hi"]))}
    seeds = per_lane(st.integers(0, 2**63))
    inputs = [{"x": np.array(per_lane(X), dtype=np.float64),
               "m": np.array(per_lane(st.integers(-5, 5)), dtype=np.int64),
               "c": np.array(per_lane(st.booleans()), dtype=bool),
               "p": (np.array(per_lane(X), dtype=np.float64), np.full(lanes, k * 0.1),
                     np.full(lanes, k, dtype=np.int64),
                     np.array(per_lane(st.booleans()), dtype=bool))} for k in range(TICKS)]
    events = [np.array(per_lane(st.booleans()), dtype=bool) for _ in range(TICKS)]
    run_lanes(model, params, seeds, inputs, events,
              data.draw(st.sampled_from([None, 2]), label="compact_lanes"))


def test_the_generator_makes_varied_charts() -> None:
    """The structures really vary: states, functions, loops, temporal logic, events, probes."""
    seen: list[str] = []

    @settings(max_examples=40, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(chartgen.charts())
    def collect(text: str) -> None:
        seen.append(text)
    collect()
    assert len(seen) == 40

    def share(pattern: str) -> int:
        return sum(bool(re.search(pattern, t, re.MULTILINE)) for t in seen)
    assert len({len(re.findall(r"^  S\d:$", t, re.MULTILINE)) for t in seen}) >= 3
    assert share(r"^  S3:$") >= 5 and share(r"^  S1:$") >= 15
    assert share(r"^  f0:$") >= 5 and share(r"for j in range") >= 5 and share(r"^  g0:$") >= 5
    assert share(r"\binf\b") >= 3 and share(r"(%|//) m\)") >= 1 and share(r"li \* 8") >= 20
    assert share(r"^    on:$") >= 5 and share(r"event: go") >= 5
    assert share(r"\bsec\)") >= 5 and share(r"every\(gi, tick\)") >= 3
    assert share(r"^    exit: ") >= 5 and share(r"condition_action") >= 5
