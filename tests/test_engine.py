"""The interpreted tick engine: Stateflow's per-tick workflow, temporal logic, functions,
determinism, reset, parameter overrides and runtime errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_errors, load_text

from ncs_fsm.engine.instance import ChartInstance, CompiledChart, TickRecord
from ncs_fsm.engine.interp import ChartRuntimeError
from ncs_fsm.engine.random import stream_key, u01
from ncs_fsm.errors import ParameterError

ORDER = """\
chart: order
sample_time: 0.1
events: [go]
data:
  a: {scope: input, type: double}
  y: {scope: output, type: int}
default:
  to: A
  action: y = 1
states:
  A:
    entry: y = 2
    during: y = 3
    exit: y = 4
    on:
      - when: every(2, tick)
        do: y = 7
      - when: after(3, tick)
        do: y = 8
    transitions:
      - to: B
        condition: a > 1
        condition_action: y = 5
        action: y = 6
      - to: C
        condition: a > 0
      - to: A
        event: go
  B:
    entry: y = 10
    transitions:
      - to: A
  C:
    entry: y = 20
"""


def _order() -> ChartInstance:
    return ChartInstance(load_text(ORDER))


def test_first_tick_is_the_default_transition() -> None:
    inst = _order()
    assert inst.state is None and inst.tick_count == 0
    r = inst.step_record({"a": 5.0})  # conditions are not tested at the first tick
    assert isinstance(r, TickRecord)
    assert (r.tick, r.state_before, r.state_after, r.fired, r.transition) == (
        0, None, "A", "default", None)
    assert r.actions == ("default.action", "A.entry")
    assert r.outputs == {"y": 2}
    assert inst.state == "A" and inst.tick_count == 1


def test_during_then_on_actions_in_order() -> None:
    inst = _order()
    inst.step({"a": 0.0})
    acts = [inst.step_record().actions for _ in range(5)]
    assert acts == [
        ("A.during",),                          # count 1
        ("A.during", "A.on[0]"),                # count 2: every(2)
        ("A.during", "A.on[1]"),                # count 3: after(3)
        ("A.during", "A.on[0]", "A.on[1]"),     # count 4: both, in list order
        ("A.during", "A.on[1]"),                # count 5
    ]
    assert inst.outputs()["y"] == 8  # the last action that ran wins


def test_transition_action_order() -> None:
    inst = _order()
    inst.step()
    r = inst.step_record({"a": 2.0})
    assert r.fired == "A -> B [a > 1]" and r.transition == 0
    assert r.fired_all == ("A -> B [a > 1]",)
    assert r.actions == ("A->B.condition_action", "A.exit", "A->B.action", "B.entry")
    assert (r.state_before, r.state_after) == ("A", "B")
    assert r.outputs["y"] == 10
    assert "A.during" not in r.actions  # a tick that fires a transition runs no during


def test_first_true_transition_in_list_order_wins() -> None:
    inst = _order()
    inst.step()
    r = inst.step_record({"a": 2.0}, events=["go"])  # all three hold: the first fires
    assert r.transition == 0 and r.state_after == "B"
    inst = _order()
    inst.step()
    r = inst.step_record({"a": 0.5}, events=["go"])  # the first fails, the second holds
    assert r.transition == 1 and r.state_after == "C"
    assert r.actions == ("A.exit", "C.entry")


def test_unconditional_transition_fires_at_the_next_tick() -> None:
    inst = _order()
    inst.step()
    inst.step({"a": 2.0})
    r = inst.step_record({"a": 0.0})
    assert r.fired == "B -> A" and r.actions == ("A.entry",)


def test_events_on_transitions() -> None:
    inst = _order()
    inst.step({"a": 0.0})
    assert inst.step_record().fired is None
    with pytest.raises(ParameterError, match="has no input event 'other'"):  # issue #13
        inst.step_record(events=["other"])
    r = inst.step_record(events=["go"])
    assert r.fired == "A -> A go" and r.transition == 2
    assert r.actions == ("A.exit", "A.entry")
    assert inst.step_record().fired is None  # events last one tick


TEMPORAL = """\
chart: temporal
sample_time: 0.1
events: [again]
data:
  ta: {scope: output, type: bool}
  tb: {scope: output, type: bool}
  tt: {scope: output, type: bool}
  te: {scope: output, type: bool}
  sa: {scope: output, type: bool}
  sb: {scope: output, type: bool}
  st: {scope: output, type: bool}
  se: {scope: output, type: bool}
  su: {scope: output, type: bool}
  tc: {scope: output, type: int}
  ts: {scope: output, type: double}
  now: {scope: output, type: double}
functions:
  show:
    inputs: {a: bool, b: bool, c: bool, d: bool, e: bool, f: bool, g: bool, h: bool, i: bool,
             n: int, s: double}
    body: |
      ta = a
      tb = b
      tt = c
      te = d
      sa = e
      sb = f
      st = g
      se = h
      su = i
      tc = n
      ts = s
      now = t
default: A
states:
  A:
    entry: &show |
      show(after(3, tick), before(3, tick), at(3, tick), every(3, tick), after(0.3, sec),
           before(0.3, sec), at(0.3, sec), every(0.3, sec), after(0.25, sec),
           temporalCount(tick), temporalCount(sec))
    during: *show
    transitions:
      - to: A
        event: again
"""


def test_temporal_logic_counts() -> None:
    inst = ChartInstance(load_text(TEMPORAL), offset=2.0)
    for k in range(13):
        o = inst.step()
        c = k  # ticks since entry
        assert (o["ta"], o["tb"], o["tt"], o["te"]) == (c >= 3, c < 3, c == 3,
                                                        c > 0 and c % 3 == 0), k
        # 0.3 s is 3 chart steps of 0.1 s (0.3 / 0.1 is 2.9999999999999996 in floating point)
        assert (o["sa"], o["sb"], o["st"], o["se"]) == (c >= 3, c < 3, c == 3,
                                                        c > 0 and c % 3 == 0), k
        assert o["su"] == (c >= 3), k  # after(0.25, sec): the first whole step at or past it
        assert o["tc"] == c and o["ts"] == pytest.approx(c * 0.1, abs=1e-12)
        assert o["now"] == pytest.approx(2.0 + k * 0.1, abs=1e-12)


def test_temporal_counter_resets_on_self_transition() -> None:
    inst = ChartInstance(load_text(TEMPORAL))
    counts = []
    for k in range(12):
        o = inst.step(events=["again"] if k == 5 else ())
        counts.append((o["tc"], o["ta"]))
    assert [c for c, _ in counts] == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 5, 6]
    assert [a for _, a in counts] == [c >= 3 for c, _ in counts]


FUNCS = """\
chart: funcs
sample_time: 0.01
data:
  x: {scope: input, type: int}
  y: {scope: output, type: int}
  z: {scope: output, type: int}
  w: {scope: output, type: double}
  trail: {scope: output, type: int}
  arr: {scope: local, type: int, size: 5}
functions:
  early:
    inputs: {v: int}
    outputs: {r: int}
    body: |
      r = 1
      if v > 0:
          return 2
      r = 3
      trail += 1
  first_big:
    inputs: {lim: int}
    outputs: {i: int}
    body: |
      i = -1
      for j in range(5):
          trail += 10
          if arr[j] > lim:
              i = j
              return
      trail += 1000
  half:
    inputs: {v: double}
    outputs: {h: double}
    body: h = v / 2
  fill:
    body: |
      for j in range(5):
          arr[j] = j * j
default: S
states:
  S:
    entry: fill()
    during: |
      trail = 0
      y = early(x)
      z = first_big(x)
      w = half(half(float(y)))
      trail += 100000
"""


def test_early_return_and_outputs() -> None:
    inst = ChartInstance(load_text(FUNCS))
    inst.step()
    assert list(inst.get("arr")) == [0, 1, 4, 9, 16]
    o = inst.step({"x": 5})
    # early(5) returns 2 at once (r = 3 and trail += 1 skipped); first_big(5) stops in the loop
    # at j = 3 (four passes, trail += 1000 skipped); the caller goes on after each call
    assert (o["y"], o["z"], o["trail"]) == (2, 3, 100040)
    assert o["w"] == 0.5
    o = inst.step({"x": 0})  # early(0) runs to its end (trail += 1); first_big(0) stops at 1
    assert (o["y"], o["z"], o["trail"]) == (3, 1, 100021)
    o = inst.step({"x": -1})
    assert (o["y"], o["z"], o["trail"]) == (3, 0, 100011)
    o = inst.step({"x": 20})  # no element is bigger: the loop runs out, no early return
    assert (o["y"], o["z"], o["trail"]) == (2, -1, 101050)
    assert o["w"] == 0.5


RANDOM = """\
chart: rnd
sample_time: 0.01
data:
  r1: {scope: output, type: double}
  r2: {scope: output, type: double}
  u: {scope: output, type: double}
  e: {scope: output, type: double}
  n: {scope: output, type: double}
  i: {scope: output, type: int}
  lo: {scope: parameter, type: double, initial: -1.0}
functions:
  draw:
    body: |
      r1 = rand()
      r2 = rand()
      u = uniform(lo, 3.0)
      e = exponential(2.0)
      n = normal(1.0, 0.5)
      i = randint(0, 10)
default: S
states:
  S:
    entry: draw()
    during: draw()
"""


def _draws(inst: ChartInstance, ticks: int) -> bytes:
    rows = []
    for _ in range(ticks):
        o = inst.step()
        rows.append([o["r1"], o["r2"], o["u"], o["e"], o["n"], float(o["i"])])
    return np.asarray(rows, dtype=np.float64).tobytes()


def test_same_seed_same_outputs_bit_for_bit() -> None:
    model = load_text(RANDOM)
    c = CompiledChart(model)
    a = _draws(ChartInstance(c, seed=7), 200)
    b = _draws(ChartInstance(model, seed=7), 200)
    assert a == b
    assert a != _draws(ChartInstance(c, seed=8), 200)
    assert a != _draws(ChartInstance(c, seed=7, name="other"), 200)


def test_instances_do_not_share_streams() -> None:
    c = CompiledChart(load_text(RANDOM))
    alone = _draws(ChartInstance(c, seed=3), 50)
    a, b = ChartInstance(c, seed=3), ChartInstance(c, seed=3, name="b")
    rows_a = []
    for _ in range(50):  # interleaved with another instance drawing from its own stream
        b.step()
        rows_a.append(_draws(a, 1))
    assert b"".join(rows_a) == alone


def test_draws_are_the_counter_based_stream() -> None:
    inst = ChartInstance(load_text(RANDOM), seed=11)
    key = stream_key(11, "rnd")
    for k in range(20):
        o = inst.step()
        assert o["r1"] == u01(key, k, 0, 0)  # site 0, first use in the tick
        assert o["r2"] == u01(key, k, 1, 0)  # site 1
        assert o["u"] == -1.0 + 4.0 * u01(key, k, 2, 0)
        assert 0 <= o["i"] < 10 and o["e"] >= 0.0


def test_reset_reproduces_the_run() -> None:
    inst = ChartInstance(load_text(RANDOM), seed=5, params={"lo": 2.0})
    first = _draws(inst, 30)
    inst.reset()
    assert inst.state is None and inst.tick_count == 0
    assert _draws(inst, 30) == first
    inst2 = ChartInstance(load_text(FUNCS))
    inst2.step()
    inst2.step({"x": 5})
    inst2.reset()
    assert list(inst2.get("arr")) == [0, 0, 0, 0, 0] and inst2.get("trail") == 0
    r = inst2.step_record()
    assert r.fired == "default" and r.tick == 0


def test_parameter_overrides() -> None:
    model = load_text(RANDOM)
    inst = ChartInstance(model, params={"lo": "2.5"})  # strings as from --set are parsed
    assert inst.params == {"lo": 2.5}
    assert inst.step()["u"] >= 2.5
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, params={"low": 1.0})
    assert str(info.value) == "chart 'rnd' has no parameter 'low'; did you mean 'lo'?"
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, params={"lo": "abc"})
    assert str(info.value) == "parameter 'lo' expects a double, got 'abc'"
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, params={"lo": True})
    assert str(info.value) == "parameter 'lo' expects a number, got True"
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, params={"r1": 1.0})  # an output is not a parameter
    assert str(info.value) == "chart 'rnd' has no parameter 'r1'; allowed: lo"


PARAMS = """\
chart: params
sample_time: 0.01
data:
  n: {scope: parameter, type: int, initial: 3}
  on: {scope: parameter, type: bool, initial: false}
  law: {scope: parameter, type: enum, values: [uniform, constant], initial: uniform}
  buf: {scope: local, type: double, size: n}
  y: {scope: output, type: int}
default: S
states:
  S:
    entry: y = size(buf)
"""


def test_parameter_types_and_sizes() -> None:
    model = load_text(PARAMS)
    inst = ChartInstance(model, params={"n": 7, "on": "true", "law": "constant"})
    assert inst.params == {"n": 7, "on": True, "law": "constant"}
    assert inst.step()["y"] == 7
    assert ChartInstance(model, params={"n": 4.0}).params["n"] == 4
    cases = {
        "n": (1.5, "parameter 'n' expects an integer, got 1.5"),
        "on": ("maybe", "parameter 'on' expects a bool, got 'maybe'"),
        "law": ("normal", "parameter 'law' must be one of uniform, constant, not 'normal'"),
    }
    for name, (value, message) in cases.items():
        with pytest.raises(ParameterError) as info:
            ChartInstance(model, params={name: value})
        assert str(info.value) == message
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, params={"n": 0})
    assert str(info.value) == "parameter 'n' sizes 'buf' and must be >= 1"


def test_unknown_input_name() -> None:
    inst = ChartInstance(load_text(ORDER))
    with pytest.raises(ParameterError) as info:
        inst.step({"aa": 1.0})
    assert str(info.value) == "chart 'order' has no input 'aa'; did you mean 'a'?"


RUNTIME = """\
chart: rt
sample_time: 0.01
data:
  j: {scope: input, type: int}
  y: {scope: output, type: int}
  arr: {scope: local, type: int, size: 3}
functions:
  put:
    inputs: {i: int}
    body: |
      y = i
      arr[i] = 1
default: S
states:
  S:
    during: |
      y = 0
      y = arr[j]
    exit: put(j)
    transitions:
      - to: T
        condition: j > 10
  T:
    entry: put(j - 20)
"""


def test_runtime_error_names_place_and_line() -> None:
    inst = ChartInstance(load_text(RUNTIME))
    inst.step({"j": 0})
    assert inst.step({"j": 2})["y"] == 0
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"j": 3})
    assert str(info.value) == ("index 3 out of range for 'arr' (size 3) (in S.during, line 18; "
                               "chart 'rt', state S, tick 2)")
    assert info.value.line == 18
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"j": -1})
    assert str(info.value) == ("index -1 out of range for 'arr' (size 3) (in S.during, line 18; "
                               "chart 'rt', state S, tick 2)")
    inst = ChartInstance(load_text(RUNTIME))
    inst.step({"j": 0})
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"j": 12})  # S.exit calls put(12): the error is inside the function
    assert str(info.value) == ("index 12 out of range for 'arr' (size 3) (in put(), line 12; "
                               "chart 'rt', state S, tick 1)")


def test_integer_division_by_zero() -> None:
    text = RUNTIME.replace("      y = arr[j]\n", "      y = 6 // j\n")
    inst = ChartInstance(load_text(text))
    inst.step({"j": 0})
    assert inst.step({"j": 2})["y"] == 3
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"j": 0})
    assert str(info.value) == ("integer division by zero (in S.during, line 18; chart 'rt', "
                               "state S, tick 2)")


def test_conversion_error_names_the_line() -> None:
    text = RUNTIME.replace("      y = arr[j]\n", "      y = floor(1.0 / float(j))\n")
    inst = ChartInstance(load_text(text))
    inst.step({"j": 1})
    assert inst.step({"j": 2})["y"] == 0
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"j": 0})  # 1 / 0.0 is inf (IEEE), which has no integer value
    assert str(info.value) == ("cannot convert inf to an integer (in S.during, line 18; "
                               "chart 'rt', state S, tick 2)")


def test_machine_follows_the_engine() -> None:
    inst = _order()
    inst.step()
    inst.step({"a": 0.5})
    assert inst.state == "C"
    assert set(inst.machine.states) == {"__inactive__", "A", "B", "C"}
    assert inst.machine.models[0].state == "C"
    inst.reset()
    assert inst.state is None
    assert inst.machine.models[0].state == "__inactive__"


def test_casts_on_assignment() -> None:
    text = """\
chart: casts
sample_time: 0.01
data:
  d: {scope: output, type: double}
  i: {scope: output, type: int}
  b: {scope: output, type: bool}
default: S
states:
  S:
    entry: |
      d = 7 // 2
      i = round(2.5) + floor(-0.5) + ceil(0.2) + int(-1.7)
      b = d > 3
"""
    o = ChartInstance(load_text(text)).step()
    assert o == {"d": 3.0, "i": 1, "b": False}
    assert type(o["d"]) is float and type(o["i"]) is int and type(o["b"]) is bool


RESERVED_BASE = """\
chart: r
sample_time: 0.1
data:
  y: {scope: output, type: double}
functions:
  init:
    body: y = 0.0
default: S
states:
  S:
    during: ACTION
"""


def test_sample_time_is_reserved_and_read_only() -> None:
    assert load_errors(RESERVED_BASE.replace("ACTION", "sample_time = 0.5")) == [
        "x.yaml:11: states.S.during: 'sample_time' is a reserved name"]
    text = RESERVED_BASE.replace("ACTION", "y = 1.0").replace(
        "  y: {scope: output, type: double}",
        "  y: {scope: output, type: double}\n  sample_time: {scope: local, type: double}")
    assert load_errors(text) == [
        "x.yaml:5: data.sample_time: 'sample_time' is a reserved name of the action language"]
    inst = ChartInstance(load_text(RESERVED_BASE.replace("ACTION", "y = sample_time * 3")))
    inst.step()
    assert inst.step() == {"y": 0.30000000000000004}


def test_a_call_without_output_is_no_value() -> None:
    assert load_errors(RESERVED_BASE.replace("ACTION", "y = init() + 1.0")) == [
        "x.yaml:11: states.S.during: function 'init' has no output, so it has no value; call it "
        "on its own line or give it 'outputs:'"]


PACKET_COPY = """\
chart: copies
sample_time: 0.1
data:
  inp:  {scope: input, type: packet}
  q:    {scope: local, type: packet, size: 3}
  out:  {scope: output, type: packet}
  i:    {scope: input, type: int}
default: S
states:
  S:
    during: |
      q[i] = inp
      out = q[i]
"""


def test_packet_copies_move_every_field_and_check_the_index() -> None:
    from ncs_fsm.packets import Packet

    inst = ChartInstance(load_text(PACKET_COPY))
    inst.step({"inp": Packet(1.0, 0.5, 7, True), "i": 0})  # first tick: default transition
    out = inst.step({"inp": Packet(2.5, 0.25, 9, True), "i": 2})["out"]
    assert out == Packet(2.5, 0.25, 9, True)
    assert inst.get("q").seq.tolist() == [0, 0, 9]
    with pytest.raises(ChartRuntimeError) as info:
        inst.step({"inp": Packet(3.0, 0.3, 10, True), "i": 3})
    assert str(info.value) == ("index 3 out of range for 'q.value' (size 3) (in S.during, "
                               "line 12; chart 'copies', state S, tick 2)")
