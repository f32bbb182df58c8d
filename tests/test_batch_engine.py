"""The batch engine against the interpreted one: lane i must equal ChartInstance(seed=seeds[i])."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from equivalence import run_both, same
from hypothesis import given, settings
from hypothesis import strategies as st

from ncs_fsm.chart.loader import load_chart, load_chart_text
from ncs_fsm.chart.model import ChartModel
from ncs_fsm.engine import batch_compile as batch_module
from ncs_fsm.engine.batch import BatchChart, BatchChartError, CompiledBatchChart
from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.engine.interp import ChartRuntimeError
from ncs_fsm.engine.ir_scalar import IRScalarChart
from ncs_fsm.errors import ParameterError
from ncs_fsm.packets import Packet

CHARTS = Path(__file__).resolve().parent.parent / "charts"


# ------------------------------------------------------------------ helpers
def packet_inputs(rng: np.random.Generator, lanes: int, period: np.ndarray,
                  held: np.ndarray) -> Callable[[int], dict[str, Any]]:
    """A new packet every period[i] ticks (phase per lane); held lanes keep it valid."""
    phase = rng.integers(0, 10, lanes)
    values = rng.standard_normal((10_000, lanes))
    state = {"seq": np.zeros(lanes, np.int64), "stamp": np.zeros(lanes)}

    def make(k: int) -> dict[str, Any]:
        new = (k + phase) % period == 0
        state["seq"] = state["seq"] + new
        state["stamp"] = np.where(new, k * 0.01, state["stamp"])
        valid = new | (held & (state["seq"] > 0))
        return {"inp": (values[k], state["stamp"].copy(), state["seq"].copy(), valid)}
    return make


# -------------------------------------------------------------- paper charts
def test_packet_drop_matches_interpreted_lane_by_lane() -> None:
    model = load_chart(str(CHARTS / "packet_drop.yaml"))
    lanes = 20
    rng = np.random.default_rng(1)
    params = {"p": np.linspace(0.0, 0.95, lanes),
              "ratio": np.array([10, 10, 5, 20, 10] * 4)}
    seeds = [int(s) for s in rng.integers(0, 2**40, lanes)]
    period = np.array([10] * 15 + [3, 7, 10, 1, 13])
    held = np.arange(lanes) % 2 == 0
    hist = run_both(model, lanes, params, seeds, packet_inputs(rng, lanes, period, held), 400)
    dropped, sent = hist[-1]["dropped"], hist[-1]["sent"]
    assert dropped[0] == 0 and (sent[held] > 0).all()  # held inputs are sampled every ratio
    assert len(set(dropped.tolist())) > 5  # lanes really have their own p and stream


@pytest.mark.parametrize("compact_lanes", [None, 2])
@pytest.mark.parametrize("sizes", [{}, {"queue_size": 4, "out_width": 2}])
def test_random_delay_matches_interpreted_lane_by_lane(sizes: dict[str, int],
                                                       compact_lanes: int | None) -> None:
    model = load_chart(str(CHARTS / "random_delay.yaml"))
    lanes = 20
    rng = np.random.default_rng(2)
    params: dict[str, Any] = {
        "law": ["uniform", "exponential", "constant", "exponential"] * 5,
        "delay_max": rng.uniform(0.005, 0.5, lanes),
        "delay_mean": rng.uniform(0.01, 0.3, lanes), **sizes}
    seeds = list(range(1000, 1000 + lanes))
    period = np.array([10] * 14 + [1, 2, 3, 5, 10, 4])
    hist = run_both(model, lanes, params, seeds,
                    packet_inputs(rng, lanes, period, np.zeros(lanes, bool)), 400,
                    compact_lanes=compact_lanes)
    last = hist[-1]
    assert (last["n_in"] > 30).all() and (last["n_out"] > 0).all()
    if sizes:
        assert last["overflow"].max() > 0  # the full queue and full frame paths ran
    assert any(h["out"].valid.sum(axis=1).max() > 1 for h in hist)  # several leave at once


@pytest.mark.parametrize(("params", "compact_lanes"),
                         [({}, None), ({"in_width": 5}, 2)])
def test_ooo_removal_matches_interpreted_lane_by_lane(params: dict[str, int],
                                                      compact_lanes: int | None) -> None:
    model = load_chart(str(CHARTS / "ooo_removal.yaml"))
    lanes = 20
    width = params.get("in_width", model.datum("in_width").initial)
    rng = np.random.default_rng(3)
    seq = np.zeros(lanes, np.int64)

    def frames(k: int) -> dict[str, Any]:
        nonlocal seq
        valid = rng.random((lanes, width)) < rng.uniform(0.0, 0.5, (lanes, 1))
        stamp = k * 0.1 + rng.uniform(-0.4, 0.1, (lanes, width))
        seqs = seq[:, None] + np.arange(width)
        seq = seq + width
        return {"inp": (rng.standard_normal((lanes, width)), stamp, seqs, valid)}
    hist = run_both(model, lanes, params, list(range(lanes)), frames, 300,
                    compact_lanes=compact_lanes)
    last = hist[-1]
    assert (last["passed"] > 0).all() and (last["discarded"] > 0).all()
    assert (last["received"] == last["passed"] + last["discarded"]).all()


# ------------------------------------------------------------ inline charts
FLOW = """
chart: flow
sample_time: 0.01
data:
  u:     {scope: input, type: double}
  k_in:  {scope: input, type: int}
  gain:  {scope: parameter, type: double, initial: 1.0}
  n:     {scope: parameter, type: int, initial: 6}
  mode:  {scope: parameter, type: enum, values: [lo, mid, hi], initial: mid}
  buf:   {scope: local, type: double, size: n}
  y:     {scope: output, type: double, initial: 0.0}
  z:     {scope: output, type: int, initial: 0}
  w:     {scope: output, type: double, initial: 0.0}
  hits:  {scope: output, type: int, initial: 0}
  flag:  {scope: output, type: bool, initial: false}
  pos:   {scope: output, type: int, initial: -1}
  tot:   {scope: output, type: double, initial: 0.0}
  mixed: {scope: output, type: double, initial: 0.0}
  h1:    {scope: output, type: int, initial: 0}
  h2:    {scope: output, type: int, initial: 0}
  q:     {scope: output, type: double, initial: 0.0}
  e:     {scope: output, type: int, initial: 0}
  when:  {scope: output, type: double, initial: 0.0}
functions:
  classify:
    inputs: {x: double}
    outputs: {c: int}
    body: |
      if x < -0.5:
          c = -1
      elif x < 0.5:
          c = 0
      else:
          c = 1
  find:
    inputs: {thr: double}
    outputs: {j: int}
    body: |
      j = -1
      for i in range(n):
          if buf[i] > thr:
              j = i
              return
      j = -2
  noisy:
    outputs: {v: double}
    body: |
      if mode == 'hi':
          v = normal(0.0, gain)
      elif mode == 'mid':
          v = uniform(-gain, gain)
      else:
          v = exponential(gain)
  scramble:
    body: |
      for i in range(0, n, 2):
          if buf[i] > 0.2:
              buf[i] = buf[i] * rand()
  hunt:
    outputs: {h: int}
    description: draws each iteration until a random return (twice a tick)
    body: |
      h = -1
      for i in range(3 * n):
          if rand() < 0.2:
              h = i
              return
  mixer:
    outputs: {acc: double}
    description: the same sites draw several times per tick, under per-lane conditions
    body: |
      acc = 0.0
      for i in range(n):
          acc = acc + (rand() if buf[i] > 0.0 else 0.5 * rand())
          if buf[i] < 0.0 or rand() < 0.5:
              acc = acc + 1.0
          if buf[i] > 0.5 and uniform(0.0, 1.0) < 0.5:
              acc = acc - 1.0
          acc = acc + (0.0 if buf[i] > 1.0 or rand() > 0.3 else 10.0)
  stats:
    body: |
      sq = where(buf > 0.0, buf, 0.0 - buf)
      big = sq > 0.5
      tot = sum(sq) + max(buf) - min(buf) + argmax(buf) - argmin(sq)
      e = first(big) * 10 + count(big) + size(buf)
      if any(big) and not all(big):
          q = sqrt(abs(tot)) + exp(-abs(u)) + log(1.0 + abs(u)) + 2.0 ** u
      else:
          q = float(floor(u * 3.0)) + ceil(u) + round(u * 2.5) + int(u * 7.0) // 2 + e % 3
default:
  to: Run
states:
  Run:
    during: |
      buf[k_in % n] = u * gain
      z = classify(u)
      if z > 0 and rand() < 0.5:
          hits += 1
      flag = u < 0.0 or rand() > 0.9
      w = noisy() if z != 0 else -1.0
      pos = find(0.3)
      scramble()
      mixed = mixer()
      h1 = hunt()
      h2 = hunt()
      stats()
      y = y + (u - y) / 8.0 + min(u, y) - max(0, z)
      if k_in % 4 == 0:
          z = z + randint(0, 10)
      when = t
"""

MACHINE = """
chart: machine
sample_time: 0.1
events: [go, halt]
data:
  x:       {scope: input, type: double}
  limit:   {scope: parameter, type: double, initial: 0.5}
  hold:    {scope: parameter, type: int, initial: 3}
  wait_s:  {scope: parameter, type: double, initial: 0.45}
  trace:   {scope: output, type: int, initial: 0}
  ticks_b: {scope: output, type: int, initial: 0}
  secs:    {scope: output, type: double, initial: 0.0}
  r:       {scope: output, type: double, initial: 0.0}
  mark:    {scope: output, type: int, initial: 0}
default:
  to: Idle
  action: trace = 1
states:
  Idle:
    entry: trace = (trace * 3 + 1) % 1000003
    exit: trace = (trace * 3 + 2) % 1000003
    transitions:
      - to: Busy
        event: go
        condition: x > limit
        condition_action: trace = (trace * 7 + 4) % 1000003
        action: trace = (trace * 3 + 3) % 1000003
      - to: Wait
        condition: after(hold, tick) and rand() < 0.3
  Busy:
    entry: r = uniform(0.0, 1.0)
    during: |
      ticks_b = temporalCount(tick)
      secs = temporalCount(sec)
    on:
      - when: every(2, tick)
        do: mark += 10
      - when: at(0.3, sec)
        do: mark += 100
    transitions:
      - to: Idle
        event: halt
      - to: Busy
        condition: before(5, tick) and x < -limit
        action: mark += 1000
      - to: Wait
        condition: after(0.7, sec)
  Wait:
    during: r = r + normal(0.0, 1.0) if x > 0 else r
    on:
      - when: every(hold, tick)
        do: mark += 7
      - when: after(wait_s, sec)
        do: trace = (trace * 3 + 5) % 1000003
    transitions:
      - to: Idle
        condition: r > 1.5 or after(6, tick)
"""


@pytest.mark.parametrize("compact_lanes", [None, 2])
def test_flow_chart_control_flow_and_draws_in_some_lanes(compact_lanes: int | None) -> None:
    """if/elif/else, loops with early return, rand in branches, and/or, a if c else b."""
    model = load_chart_text(FLOW)
    lanes = 12
    rng = np.random.default_rng(4)
    params = {"gain": rng.uniform(0.2, 2.0, lanes),
              "mode": ["lo", "mid", "hi"] * 4}
    u = rng.standard_normal((300, lanes))
    hist = run_both(model, lanes, params, list(range(7, 7 + lanes)),
                    lambda k: {"u": u[k], "k_in": np.full(lanes, k)}, 300,
                    offset=np.linspace(0.0, 1.0, lanes), compact_lanes=compact_lanes)
    pos = np.array([h["pos"] for h in hist])
    assert {-2, 0}.issubset(set(pos.ravel().tolist()))  # returned early and ran to the end
    assert hist[-1]["hits"].min() > 0
    assert same(hist[3]["when"], 0.03 + np.linspace(0.0, 1.0, lanes))


def test_machine_transitions_events_temporal_logic() -> None:
    model = load_chart_text(MACHINE)
    lanes = 16
    rng = np.random.default_rng(5)
    params = {"limit": rng.uniform(0.0, 1.0, lanes), "hold": rng.integers(1, 6, lanes),
              "wait_s": rng.choice([0.25, 0.3, 0.5], lanes)}
    x = rng.standard_normal((400, lanes))
    go = rng.random((400, lanes)) < 0.5
    halt = rng.random((400, lanes)) < 0.1
    seen: set[str | None] = set()
    batch = BatchChart(model, lanes, params, list(range(lanes)))
    for k in range(30):
        batch.step({"x": x[k]}, {"go": go[k], "halt": halt[k]})
        seen.update(batch.state_names())
    assert seen == {"Idle", "Busy", "Wait"}
    hist = run_both(model, lanes, params, list(range(lanes)), lambda k: {"x": x[k]}, 400,
                    events=lambda k: {"go": go[k], "halt": halt[k]})
    assert (hist[-1]["mark"] > 0).all()
    assert hist[-1]["ticks_b"].max() > 0 and hist[-1]["secs"].max() > 0


def test_sparse_loops_are_compacted(monkeypatch: pytest.MonkeyPatch) -> None:
    """With compaction on, the pop loop of random_delay finishes on compacted lanes."""
    calls = []
    real = batch_module.compact

    def counting(S: list[Any], lanes: np.ndarray, *args: Any) -> list[Any]:
        calls.append(len(lanes))
        return real(S, lanes, *args)
    monkeypatch.setattr(batch_module, "compact", counting)
    model = load_chart(str(CHARTS / "random_delay.yaml"))
    lanes = 64
    rng = np.random.default_rng(6)
    run_both(model, lanes, {"delay_max": rng.uniform(0.0, 0.3, lanes)}, list(range(lanes)),
             packet_inputs(rng, lanes, np.full(lanes, 10), np.zeros(lanes, bool)), 100,
             compact_lanes=16)
    assert calls and max(calls) <= lanes // 4
    calls.clear()
    off = BatchChart(model, lanes, {"delay_max": rng.uniform(0.0, 0.3, lanes)},
                     compact_lanes=None)
    for k in range(60):
        off.step({"inp": (1.0, k * 0.01, k, k % 10 == 0)})
    assert off.get("n_out").min() > 0 and not calls  # loops ran, never compacted


def test_reset_tick_fast_path_get_and_common_seed() -> None:
    model = load_chart(str(CHARTS / "packet_drop.yaml"))
    compiled = CompiledBatchChart(model)
    batch = BatchChart(compiled, 5, {"p": 0.5}, seeds=42, name="link")
    ref = ChartInstance(model, {"p": 0.5}, seed=42, name="link")
    first = []
    for k in range(50):
        batch.set_inputs({"inp": (1.0, k * 0.01, k, True)})
        batch.tick()
        ref.step({"inp": Packet(1.0, k * 0.01, k, True)})
        first.append(batch.get("dropped"))
    assert (first[-1] == first[-1][0]).all()  # one seed: every lane draws the same
    assert first[-1][0] == ref.get("dropped") and batch.tick_count == 50
    assert batch.get("p").tolist() == [0.5] * 5
    batch.reset()
    assert batch.state_names() == [None] * 5 and batch.tick_count == 0
    for k in range(50):
        batch.step({"inp": (1.0, k * 0.01, k, True)})
    assert np.array_equal(batch.get("dropped"), first[-1])
    assert batch.state_names() == ["Sample"] * 5 and batch.active.tolist() == [0] * 5


# ----------------------------------------------------------------- rejections
LOOPS = """
chart: loops
sample_time: 0.1
data:
  n: {scope: parameter, type: int, initial: 3}
  y: {scope: output, type: int, initial: 0}
functions:
  acc:
    body: |
      y = 0
      for i in range(n):
          y += i
default: S
states:
  S:
    during: acc()
"""


def test_loop_bounds_differing_between_lanes_are_rejected_with_the_line() -> None:
    model = load_chart_text(LOOPS, "charts/loops.yaml")
    with pytest.raises(BatchChartError) as info:
        BatchChart(model, 3, {"n": [1, 2, 3]})
    assert str(info.value).startswith("charts/loops.yaml:11: batch engine: range() bounds")
    assert info.value.diagnostic.line == 11
    inst = ChartInstance(model, {"n": 3})  # the interpreted engine still runs it
    assert [inst.step()["y"] for _ in range(2)] == [0, 3]
    batch = BatchChart(model, 3, {"n": [4, 4, 4]})
    batch.step()
    assert batch.step()["y"].tolist() == [6, 6, 6]


def test_size_parameters_differing_between_lanes_are_rejected() -> None:
    model = load_chart(str(CHARTS / "random_delay.yaml"))
    with pytest.raises(BatchChartError, match=r"random_delay\.yaml:\d+: batch engine: "
                                              r"parameter 'queue_size' sizes 'q'"):
        BatchChart(model, 2, {"queue_size": [8, 16]})
    with pytest.raises(ParameterError, match="one per lane"):
        BatchChart(model, 3, {"delay_max": [0.1, 0.2]})
    with pytest.raises(ParameterError, match="no parameter 'dealy_max'"):
        BatchChart(model, 3, {"dealy_max": 0.1})


ERRS = """
chart: errs
sample_time: 0.1
data:
  i: {scope: input, type: int}
  a: {scope: local, type: double, size: 4}
  y: {scope: output, type: double, initial: 0.0}
  z: {scope: output, type: int, initial: 0}
default: S
states:
  S:
    during: |
      y = a[i] if i >= 0 and i < 4 else -1.0
      if i < 0 or a[i] >= 0.0:
          y = y + 0.5
      if i >= 0:
          a[i] = 2.0
          z = 10 // (i - 1)
"""


def test_runtime_errors_only_in_lanes_that_execute() -> None:
    model = load_chart_text(ERRS)
    batch = BatchChart(model, 3)
    batch.step({"i": 9})  # the default transition: no action runs
    out = batch.step({"i": [-3, 0, 2]})  # lane 0 skips; no lane indexes out of range
    assert out["y"].tolist() == [-0.5, 0.5, 0.5] and out["z"].tolist() == [0, -10, 10]
    with pytest.raises(ChartRuntimeError, match=r"index 7 out of range for 'a' .*lane 2"):
        batch.step({"i": [-3, 0, 7]})
    fresh = BatchChart(model, 3)
    fresh.step()
    with pytest.raises(ChartRuntimeError, match=r"integer division by zero in lane 1 ") as mine:
        fresh.step({"i": [-3, 1, 2]})
    ref = ChartInstance(model)
    ref.step()
    with pytest.raises(ChartRuntimeError, match="integer division by zero") as theirs:
        ref.step({"i": 1})
    line = ERRS.splitlines().index("          z = 10 // (i - 1)") + 1  # failing statement
    assert mine.value.line == theirs.value.line == line
    tail = f"(in S.during, line {line}; chart 'errs', state S, tick 1)"
    assert str(mine.value) == "integer division by zero in lane 1 " + tail
    assert str(theirs.value) == "integer division by zero " + tail


# ----------------------------------------------------------------- hypothesis
@settings(max_examples=20, deadline=None, derandomize=True)
@given(lanes=st.integers(1, 4), data=st.data())
def test_flow_chart_random_inputs_and_parameters(lanes: int, data: st.DataObject) -> None:
    model = _flow_model()
    floats = st.floats(-3.0, 3.0, allow_nan=False)
    gain = data.draw(st.lists(st.floats(0.0, 5.0), min_size=lanes, max_size=lanes))
    mode = data.draw(st.lists(st.sampled_from(["lo", "mid", "hi"]), min_size=lanes,
                              max_size=lanes))
    n = data.draw(st.integers(1, 9))
    seeds = data.draw(st.lists(st.integers(0, 2**63), min_size=lanes, max_size=lanes))
    ticks = 40
    u = np.array(data.draw(st.lists(floats, min_size=ticks * lanes, max_size=ticks * lanes)))
    u = u.reshape(ticks, lanes)
    k_in = np.array(data.draw(st.lists(st.integers(0, 50), min_size=ticks, max_size=ticks)))
    run_both(model, lanes, {"gain": gain, "mode": mode, "n": n}, seeds,
             lambda k: {"u": u[k], "k_in": np.full(lanes, k_in[k])}, ticks,
             compact_lanes=data.draw(st.sampled_from([None, 2])))


@settings(max_examples=15, deadline=None, derandomize=True)
@given(lanes=st.integers(1, 4), data=st.data())
def test_random_delay_random_inputs_and_parameters(lanes: int, data: st.DataObject) -> None:
    model = _delay_model()
    per_lane = {
        "law": st.sampled_from(["uniform", "exponential", "constant"]),
        "delay_max": st.floats(0.0, 0.3), "delay_mean": st.floats(0.001, 1.0)}
    params: dict[str, Any] = {k: data.draw(st.lists(s, min_size=lanes, max_size=lanes))
                              for k, s in per_lane.items()}
    params["queue_size"] = data.draw(st.integers(1, 8))
    params["out_width"] = data.draw(st.integers(1, 4))
    seeds = data.draw(st.lists(st.integers(0, 2**32), min_size=lanes, max_size=lanes))
    ticks = 60
    valid = np.array(data.draw(st.lists(st.booleans(), min_size=ticks * lanes,
                                        max_size=ticks * lanes))).reshape(ticks, lanes)
    run_both(model, lanes, params, seeds,
             lambda k: {"inp": (np.full(lanes, float(k)), np.full(lanes, k * 0.01),
                                np.full(lanes, k), valid[k])}, ticks,
             compact_lanes=data.draw(st.sampled_from([None, 2])))


_CACHE: dict[str, ChartModel] = {}


def _flow_model() -> ChartModel:
    if "flow" not in _CACHE:
        _CACHE["flow"] = load_chart_text(FLOW)
    return _CACHE["flow"]


def _delay_model() -> ChartModel:
    if "delay" not in _CACHE:
        _CACHE["delay"] = load_chart(str(CHARTS / "random_delay.yaml"))
    return _CACHE["delay"]


COND = """
chart: cond
sample_time: 0.1
data:
  i: {scope: input, type: int}
  a: {scope: local, type: double, size: 3}
  y: {scope: output, type: int, initial: 0}
default: A
states:
  A:
    transitions:
      - to: B
        condition: i >= 0 and a[i] > -1.0
  B:
    entry: y = 1
"""


def test_condition_errors_name_the_transition() -> None:
    model = load_chart_text(COND)
    batch = BatchChart(model, 2)
    batch.step({"i": -1})
    out = batch.step({"i": [-1, 2]})  # lane 0 never indexes: 'and' short-circuits there
    assert out["y"].tolist() == [0, 1] and batch.state_names() == ["A", "B"]
    with pytest.raises(ChartRuntimeError, match=r"index 5 out of range for 'a' \(size 3\) "
                                                r"in lane 0 \(in A -> B \[.*\]: condition"):
        batch.step({"i": [5, 0]})


# ------------------------------------------- argument conversion and sample_time, both engines
ARGS = """
chart: args
sample_time: 0.1
data:
  n: {scope: input, type: int}
  y: {scope: output, type: double, initial: 1.0}
  z: {scope: output, type: double, initial: 1.0}
functions:
  neg:
    inputs: {x: double}
    outputs: {r: double}
    body: |
      r = -x
default: S
states:
  S:
    during: |
      y = neg(n)
      z = 1.0 / neg(n)
"""


def test_int_argument_to_a_double_input_is_converted_in_both_engines() -> None:
    """An int passed to a double input becomes a double, as in an assignment: -x of 0 is -0.0
    (so 1.0 / neg(0) is -inf), in the interpreted engine as in the batch engine."""
    model = load_chart_text(ARGS)
    n = np.array([0, 3, -2, 0])
    hist = run_both(model, 4, {}, [0] * 4, lambda k: {"n": n}, 3)  # bit for bit: -0.0 != 0.0
    assert np.signbit(hist[-1]["y"]).tolist() == [True, True, False, True]
    assert hist[-1]["z"].tolist() == [-np.inf, 1.0 / -3.0, 0.5, -np.inf]
    ref = ChartInstance(model)
    ref.step({"n": 0})
    out = ref.step({"n": 0})
    assert type(out["y"]) is float and np.signbit(out["y"]) and out["z"] == -np.inf


NEG_ZERO = """
chart: negzero
sample_time: 0.01
data:
  a:  {scope: local, type: double, initial: -0.0}
  v:  {scope: local, type: double, size: 3, initial: -0.0}
  p:  {scope: local, type: double, initial: 0.0}
  y:  {scope: output, type: double, initial: 1.0}
  w:  {scope: output, type: double, initial: 1.0}
  z:  {scope: output, type: double, initial: 1.0}
default: S
states:
  S:
    during: |
      y = 1.0 / (a + a)
      w = 1.0 / v[2]
      z = 1.0 / p
"""


def test_a_negative_zero_initial_value_stays_negative_in_both_engines() -> None:
    """Data start at their initial value to the bit: -0.0 (scalar and array) is not +0.0."""
    hist = run_both(load_chart_text(NEG_ZERO), 3, {}, [0] * 3, lambda k: {}, 2)
    assert hist[-1]["y"].tolist() == hist[-1]["w"].tolist() == [-np.inf] * 3
    assert hist[-1]["z"].tolist() == [np.inf] * 3


SAMPLE_TIME = """
chart: st
sample_time: 0.01
data:
  d:     {scope: input, type: double}
  ts:    {scope: output, type: double, initial: 0.0}
  steps: {scope: output, type: int, initial: 0}
  q:     {scope: output, type: double, initial: 0.0}
default: S
states:
  S:
    during: |
      ts = sample_time
      steps = floor(d / sample_time + 1e-9)
      q = steps * sample_time
"""


@pytest.mark.parametrize(("ts", "want"), [(None, [29, 7, 0, 20]), (0.02, [14, 3, 0, 10])])
def test_sample_time_is_that_of_the_model_run(ts: float | None, want: list[int]) -> None:
    """``sample_time`` is read from the model the engine runs, so a diagram's override
    (``dataclasses.replace(model, sample_time=...)``) applies in both engines."""
    model = load_chart_text(SAMPLE_TIME)
    if ts is not None:
        model = dataclasses.replace(model, sample_time=ts)
    step = model.sample_time
    d = np.array([0.29, 0.07, 0.005, 0.2])
    hist = run_both(model, 4, {}, [0] * 4, lambda k: {"d": d}, 2)
    assert hist[-1]["ts"].tolist() == [step] * 4
    assert hist[-1]["steps"].tolist() == want  # 0.29 / 0.01 is 28.999999999999996
    assert hist[-1]["q"].tolist() == [w * step for w in want]


@pytest.mark.parametrize(("ts", "want"), [(None, [29, 57, 20, 5]), (0.02, [14, 28, 10, 2])])
def test_random_delay_counts_steps_of_its_sample_time(ts: float | None,
                                                      want: list[int]) -> None:
    """random_delay.yaml quantises with floor(d / sample_time + 1e-9): a constant delay of a whole
    number of steps (0.29 s, 0.57 s) is that many steps, at the sample time the chart runs at."""
    model = load_chart(str(CHARTS / "random_delay.yaml"))
    if ts is not None:
        model = dataclasses.replace(model, sample_time=ts)
    lanes = 4
    params = {"law": "constant", "delay_max": np.array([0.29, 0.57, 0.2, 0.057])}

    def inputs(k: int) -> dict[str, Any]:
        return {"inp": (np.ones(lanes), np.zeros(lanes), np.zeros(lanes, np.int64),
                        np.full(lanes, k == 0))}
    hist = run_both(model, lanes, params, list(range(lanes)), inputs, 70)
    assert hist[0]["delay"].tolist() == [w * model.sample_time for w in want]
    left = [next(k for k, o in enumerate(hist) if o["out"].valid[i].any()) for i in range(lanes)]
    assert left == want


# --------------------------------------------------------------- fast paths
def _ooo_frames(lanes: int, width: int, seed: int) -> Callable[[int], dict[str, Any]]:
    rng = np.random.default_rng(seed)

    def frames(k: int) -> dict[str, Any]:
        rate = 0.6 if k % 3 == 0 else 0.04  # some steps, packets arrive in few lanes
        valid = rng.random((lanes, width)) < rng.uniform(0.0, rate, (lanes, 1))
        stamp = k * 0.1 + rng.uniform(-0.4, 0.1, (lanes, width))
        seqs = k * width + np.broadcast_to(np.arange(width), (lanes, width))
        return {"inp": (rng.standard_normal((lanes, width)), stamp, seqs, valid)}
    return frames


def test_row_reductions_on_fewer_rows_match(monkeypatch: pytest.MonkeyPatch) -> None:
    """first/argmax/any/... of a row-local argument, computed on just the executing rows (few
    lanes) or a block of rows at a time (large arrays), still give every lane's own value."""
    from ncs_fsm.engine import batch_ops
    monkeypatch.setattr(batch_ops, "_ROWS_MIN", 0)  # small test batches take both paths
    monkeypatch.setattr(batch_ops, "_BLOCK", 20)
    real = batch_ops.row_storage
    seen: list[str] = []

    def spy(S: list[Any], rows: Any, n: int, *args: Any) -> list[Any]:
        seen.append("block" if isinstance(rows, slice) else "rows")
        return real(S, rows, n, *args)
    monkeypatch.setattr(batch_ops, "row_storage", spy)
    lanes = 24
    rng = np.random.default_rng(8)
    delay = load_chart(str(CHARTS / "random_delay.yaml"))
    run_both(delay, lanes, {"delay_max": rng.uniform(0.0, 0.35, lanes), "queue_size": 12},
             list(range(lanes)), packet_inputs(rng, lanes, np.full(lanes, 4),
                                               np.zeros(lanes, bool)), 120)
    assert {"block", "rows"} <= set(seen)
    seen.clear()
    ooo = load_chart(str(CHARTS / "ooo_removal.yaml"))
    hist = run_both(ooo, lanes, {"in_width": 4}, list(range(lanes)),
                    _ooo_frames(lanes, 4, 9), 80)
    assert {"block", "rows"} <= set(seen) and (hist[-1]["passed"] > 0).all()
    seen.clear()
    u = rng.standard_normal((80, 8)) * 1.5
    hist = run_both(load_chart_text(ROWS), 8, {}, list(range(8)), lambda k: {"u": u[k]}, 80)
    assert {"block", "rows"} <= set(seen)
    for key in ("p", "q", "r", "p2"):  # the reductions really vary between lanes and ticks
        assert len(np.unique([h[key] for h in hist])) > 2, key


ROWS = """
chart: rows
sample_time: 0.1
data:
  u:  {scope: input, type: double}
  a:  {scope: local, type: double, size: 6}
  b:  {scope: local, type: int, size: 6}
  p:  {scope: output, type: int, initial: 0}
  q:  {scope: output, type: int, initial: 0}
  r:  {scope: output, type: int, initial: 0}
  c:  {scope: output, type: int, initial: 0}
  s:  {scope: output, type: double, initial: 0.0}
  f1: {scope: output, type: bool, initial: false}
  f2: {scope: output, type: bool, initial: false}
  p2: {scope: output, type: int, initial: -5}
  m2: {scope: output, type: double, initial: 0.0}
functions:
  fill:
    body: |
      for i in range(6):
          a[i] = u * (i - 2.5) + 0.1 * b[i]
          b[i] = (b[i] * 3 + i + 1) % 5
default: S
states:
  S:
    during: |
      fill()
      p = first((a > 0.3) & (b != 1))
      q = argmax(where(a > 0.0, a, -inf))
      r = argmin(abs(a) + b)
      c = count((a < u) | (b > 2))
      s = max(a * 2.0 - b) + min(-a) + max(sqrt(abs(a)))
      f1 = any(a > t)
      f2 = all((b >= 0) & (a > -9.0))
      if u > 1.2:
          p2 = first(a > b * u)
          m2 = max(where(b > 1, a, 0.0 - a))
"""


def _unmasked_keys(model: ChartModel) -> dict[str, list[str]]:
    from ncs_fsm.engine.batch_lanes import unmasked_stores
    from ncs_fsm.engine.batch_storage import lane_layout
    arrays = lane_layout(model).local_arrays
    found: dict[str, list[str]] = {}

    def walk(stmts: tuple[Any, ...], u: Any, out: list[str]) -> None:
        for x in stmts:
            if id(x) in u.assigns:
                out.append(f"{x.key}@{x.line}")
            if id(x) in u.loops:
                out.append(f"for {x.var}")
            for sub in ("body", "orelse"):
                walk(getattr(x, sub, ()), u, out)
    for f in model.functions:
        u = unmasked_stores(f.name, f.outputs, f.body.stmts, arrays)
        out: list[str] = []
        walk(f.body.stmts, u, out)
        if out:
            found[f.name] = sorted(out)
    return found


def test_stores_that_need_no_mask_are_found() -> None:
    """A local every read of which follows its assignment at the top of a function (or loop)
    body, or a loop variable read only in its loop, may be written in every lane; nothing read
    before it is assigned, after a possible return (outputs), or only sometimes assigned."""
    flow = _flow_model()
    line = {text.strip(): k + 1 for k, text in enumerate(FLOW.splitlines())}
    got = _unmasked_keys(flow)
    assert got == {
        "find": sorted([f"find::j@{line['j = -1']}", "for find::i"]),  # not j = i, not j = -2
        "hunt": sorted([f"hunt::h@{line['h = -1']}", "for hunt::i"]),  # not h = i
        "mixer": sorted([f"mixer::acc@{line['acc = 0.0']}", "for mixer::i"]),  # acc = acc + ..
        "scramble": ["for scramble::i"],
    }  # classify and noisy assign in branches; stats writes data and array locals

    def at(chart: str, text: str) -> int:
        lines = (CHARTS / f"{chart}.yaml").read_text().splitlines()
        return next(k + 1 for k, t in enumerate(lines) if t.strip() == text)
    sel = at("random_delay", "n = first(q.valid & (q_due <= now))")
    delay = _unmasked_keys(_delay_model())
    assert delay == {"pop": ["for pop::j", f"pop::n@{at('random_delay', 'n = sel_q()')}"],
                     "sel_q": [f"sel_q::n@{sel}"]}
    ooo = _unmasked_keys(load_chart(str(CHARTS / "ooo_removal.yaml")))
    first_n = at("ooo_removal", "n = -1")  # not the second n = -1, inside an if
    assert ooo == {"sel_q": [f"sel_q::n@{first_n}"]}  # in_q has no loop (and no locals)


LONG_TAIL = """
chart: tails
sample_time: 0.1
data:
  x: {scope: input, type: int}
  y: {scope: output, type: int, initial: 0}
functions:
  walk:
    body: |
      y = 0
      for i in range(40):
          if i >= x:
              return
          y += i
default: S
states:
  S:
    during: walk()
"""


def test_loops_are_compacted_only_when_their_tails_are_long(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A loop that keeps running for many iterations in few lanes finishes on compacted lanes
    every time; one whose few remaining lanes soon stop (random_delay's pop loop) after the
    first time no longer pays for compacting. Results are the same either way."""
    calls: list[int] = []
    real = batch_module.compact

    def counting(S: list[Any], lanes: np.ndarray, *args: Any) -> list[Any]:
        calls.append(len(lanes))
        return real(S, lanes, *args)
    monkeypatch.setattr(batch_module, "compact", counting)
    lanes, ticks = 16, 30
    x = np.where(np.arange(lanes) == 5, 40, np.arange(lanes) % 3)
    hist = run_both(load_chart_text(LONG_TAIL), lanes, {}, [0] * lanes, lambda k: {"x": x},
                    ticks, compact_lanes=4)
    assert hist[-1]["y"][5] == sum(range(40)) and len(calls) == ticks - 1
    calls.clear()
    rng = np.random.default_rng(6)
    lanes = 64
    run_both(_delay_model(), lanes, {"delay_max": rng.uniform(0.0, 0.3, lanes)},
             list(range(lanes)), packet_inputs(rng, lanes, np.full(lanes, 10),
                                               np.zeros(lanes, bool)), 100,
             compact_lanes=16)
    assert 1 <= len(calls) <= 5  # compacting every tick, as before, made about 90 calls


def test_temporal_tests_the_same_in_every_lane_are_decided_once() -> None:
    """A state all lanes entered together keeps one counter (a numpy scalar) and every(ratio)
    with one ratio for the batch is one Python test; the lanes still match one by one."""
    model = load_chart(str(CHARTS / "packet_drop.yaml"))
    lanes = 12
    rng = np.random.default_rng(10)
    params = {"p": rng.uniform(0.0, 0.9, lanes), "ratio": 4}
    period = np.array([4, 1, 3, 7] * 3)
    hist = run_both(model, lanes, params, list(range(lanes)),
                    packet_inputs(rng, lanes, period, np.arange(lanes) % 2 == 0), 120)
    assert (hist[-1]["sent"] > 0).all() and hist[-1]["dropped"].max() > 0
    batch = BatchChart(model, lanes, params)
    for k in range(9):
        batch.step({"inp": (1.0, 0.01 * k, k, True)})
    assert np.ndim(batch.S[batch.compiled.layout.counts["Sample"]]) == 0
    assert batch.get("sent").tolist() == [3] * lanes  # ticks 0, 4 and 8


NESTED_ERROR = """\
chart: err
sample_time: 1.0
data:
  a: {scope: local, type: int, size: 3}
  i: {scope: local, type: int, initial: 5}
default: P
states:
  P:
    default: X
    states:
      X:
        during: a[i] = 1
"""


def test_runtime_error_names_the_nested_state_executing() -> None:
    """The tick context of a failing action in a substate is the substate's path, as in the
    interpreted engine."""
    model = load_chart_text(NESTED_ERROR)
    batch, inst = BatchChart(model, 2), ChartInstance(model)
    batch.step()
    inst.step()
    with pytest.raises(ChartRuntimeError) as got:
        batch.step()
    with pytest.raises(ChartRuntimeError) as want:
        inst.step()
    assert "in P.X.during, line 12; chart 'err', state P.X, tick 1" in str(got.value)
    assert str(want.value).split("(in ")[1] == str(got.value).split("(in ")[1]


def test_trace_of_a_flat_chart_equals_the_interpreted_one() -> None:
    """trace=True: last_actions()/last_fired() per lane equal TickRecord.actions/fired_all;
    the untraced batch gives the same outputs."""
    model = load_chart(str(CHARTS / "packet_drop.yaml"))
    lanes = 3
    traced = BatchChart(model, lanes, seeds=[1, 2, 3], trace=True)
    plain = BatchChart(model, lanes, seeds=[1, 2, 3])
    refs = [ChartInstance(model, seed=s) for s in (1, 2, 3)]
    for k in range(25):
        pkt = (float(k), 0.01 * k, k, True)
        a, b = traced.step({"inp": pkt}), plain.step({"inp": pkt})
        assert a["sent"].tolist() == b["sent"].tolist()
        acts, fired = traced.last_actions(), traced.last_fired()
        for i, ref in enumerate(refs):
            rec = ref.step_record({"inp": Packet(*pkt)})
            assert acts[i] == tuple(rec.actions) and fired[i] == tuple(rec.fired_all)
    assert any(acts)  # the chart's during and on actions are recorded


# ------------------------------------------------------------------ events (issue #13)
# Broadcasts run on the lanes that executed the send (design events-junctions-messages.md,
# 9.4); draws keep counting per lane across nested dispatches (13.2). Stateflow: "Broadcast
# Local Events to Synchronize Parallel States",
# https://mathworks.com/help/stateflow/ug/broadcasting-events-to-synchronize-states.html
BROADCASTS = """\
chart: broadcasts
sample_time: 1
decomposition: parallel
events: {go: {scope: input}, F: {scope: local}, G: {scope: local}}
data:
  k: {scope: input, type: int}
  x: {scope: output, type: double}
  n: {scope: output, type: int}
states:
  R1:
    default: A
    states:
      A:
        during: x = x + rand()
        on:
          - {when: go, do: "if k > 0:\\n    send(F)\\nif k > 1:\\n    send(G, R2)\\nn += 1"}
          - {when: F, do: x = x + 10 * rand()}
        transitions: [{to: B, condition: k > 2, action: "send(F)"}]
      B: {entry: "x = x + rand()", transitions: [{to: A, event: go}]}
  R2:
    default: X
    states:
      X:
        during: x = x + 100 * rand()
        transitions: [{to: Y, event: F, condition: rand() < 0.7}]
      Y:
        on: [{when: "every(2, G)", do: n += 100}]
        transitions: [{to: X, event: F, condition: temporalCount(G) > 2}]
"""


def test_lanes_with_different_broadcast_patterns_match_the_reference() -> None:
    model = load_chart_text(BROADCASTS)
    lanes = 6
    rng = np.random.default_rng(5)
    ks = rng.integers(0, 4, size=(12, lanes))
    gos = rng.random((12, lanes)) < 0.6
    seeds = list(range(10, 10 + lanes))
    batch = BatchChart(model, lanes, seeds=seeds, trace=True)
    refs = [ChartInstance(model, seed=s) for s in seeds]
    scalars = [IRScalarChart(model, seed=s) for s in seeds]  # the lowering's one-lane path
    mixed = 0  # ticks at which some lanes broadcast and others did not
    for t in range(12):
        batch.step({"k": ks[t]}, {"go": gos[t]})
        acts, fired, names = batch.last_actions(), batch.last_fired(), batch.state_names()
        for i, ref in enumerate(refs):
            ev = ["go"] if gos[t, i] else []
            r = ref.step_record({"k": int(ks[t, i])}, events=ev)
            s = scalars[i].step_record({"k": int(ks[t, i])}, events=ev)
            assert acts[i] == r.actions == s.actions, (t, i)
            assert s.outputs == r.outputs, (t, i)
            assert fired[i] == tuple(r.fired_all), (t, i)
            assert names[i] == r.state_after, (t, i)
            assert batch.get("x")[i] == r.outputs["x"], (t, i)  # the same draws, bit for bit
            assert batch.get("n")[i] == r.outputs["n"], (t, i)
        sent = [any(label.startswith("send(") for label in a) for a in acts]
        mixed += any(sent) and not all(sent)
    assert mixed >= 3


DEEP = """\
chart: deep
sample_time: 1
events: {E: {scope: local}}
data: {k: {scope: input, type: int}}
default: A
states:
  A:
    during: "if k > 0:\\n    send(E)"
"""


def test_broadcast_depth_limit_names_the_lane() -> None:
    model = load_chart_text(DEEP)
    batch = BatchChart(model, 4)
    batch.step({"k": 0})
    batch.step({"k": 0})
    with pytest.raises(ChartRuntimeError) as exc:
        batch.step({"k": np.array([0, 0, 1, 1])})
    text = str(exc.value)
    assert text.startswith("limit max_broadcast_depth (16) exceeded: ")
    assert "send(E) in lane 2 " in text and "chart 'deep', state A, tick 2" in text
    ref = ChartInstance(model)
    ref.step({"k": 0})
    ref.step({"k": 0})
    with pytest.raises(ChartRuntimeError) as rexc:
        ref.step({"k": 1})
    assert str(rexc.value) == text.replace(" in lane 2", "")  # the same message and tick
