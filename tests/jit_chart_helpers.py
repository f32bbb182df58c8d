"""Compare the compiled chart harness (ncs_fsm.engine.jit.chart_run) with the IR-scalar path and
the batch engine (test helper).

:func:`check_compiled` runs per-lane :class:`~statechart_helpers.Step` lists on the three and
asserts, lane by lane and tick by tick, that the compiled code holds exactly what the IR-scalar
path holds after every tick: every storage key of the chart (data, outputs and output events'
counts, locals, state and event counters, region keys, the lowering's keys) and the random draw
table; that the batch engine's outputs are the same; and that a run-time error stops the
compiled code, the IR-scalar path and the batch engine at the same tick (the batch engine's
message, as the compiled engine reports it). The compiled engine records no chart trace, so
action and fired labels are not compared. A reset step is dropped (a diagram never resets a
chart mid-run), from every engine alike.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from statechart_helpers import Step, _item

from ncs_fsm.chart.model import ChartModel
from ncs_fsm.engine import ir_scalar
from ncs_fsm.engine.batch import BatchChart
from ncs_fsm.engine.batch_messages import queue_keys
from ncs_fsm.engine.failures import ChartRuntimeError
from ncs_fsm.engine.jit.chart_run import ChartRun, run_chart

# hypothesis examples per generator family against compiled code (each one is a numba compile,
# 2-5 s of CPU for a chart of a few states, ~20 s for one of a dozen), and the most states of a
# generated chart compiled (larger ones are discarded)
EXAMPLES = int(os.environ.get("NCS_FSM_JIT_EXAMPLES", "2"))
MAX_STATES = int(os.environ.get("NCS_FSM_JIT_MAX_STATES", "4"))
COMPARED = [0]  # charts compared in this process (bench/jit_charts.py reports it)


def lane_arrays(model: ChartModel, lanes: Sequence[Sequence[Step]]
                ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per-tick (lanes, ticks) inputs (an input a step does not set keeps its value) and input
    events of ``lanes``."""
    ticks = len(lanes[0])
    names = sorted({n for lane in lanes for s in lane for n in s.inputs})
    inputs: dict[str, np.ndarray] = {}
    for n in names:
        d = model.datum(n)
        a = np.zeros((len(lanes), ticks), dtype=np.float64 if d.kind_of(n) == "double"
                     else np.int64)
        for i, lane in enumerate(lanes):
            v: Any = d.initial
            for k, s in enumerate(lane):
                v = s.inputs.get(n, v)
                a[i, k] = v
        inputs[n] = a
    events = {e: np.array([[e in s.events for s in lane] for lane in lanes], dtype=bool)
              for e in model.events}
    return inputs, events


def _copy(v: Any) -> Any:
    return v.copy() if isinstance(v, np.ndarray) else v


def _ir_scalar(model: ChartModel, steps: Sequence[Step], seed: int,
               run: ChartRun) -> tuple[list[dict[str, Any]], list[Any], int]:
    """One lane on the IR-scalar path: per tick every storage key the compiled layout holds,
    the draw table and the outputs; the tick of its error (-1: none)."""
    chart = ir_scalar.IRScalarChart(model, seed=seed)
    lay = run.layout
    queues = queue_keys(model)
    qkeys = {k for k, _kind, _m in queues} | {m.n_key for _k, _kind, m in queues}
    keys = [k for k in (*lay.dbl, *lay.ints, *lay.arrays) if k and k not in qkeys]
    values: list[dict[str, Any]] = []
    outputs: list[Any] = []
    for k, s in enumerate(steps):
        try:
            outputs.append(chart.step(s.inputs, s.events, s.messages or None))
        except ChartRuntimeError:
            return values, outputs, k
        got = {key: _copy(chart.s[chart.slots[key]]) for key in keys}
        got[""] = chart.tick_count
        got["::draws"] = list(chart.s[chart.slots.occ])
        for key, _kind, m in queues:  # a queue: a list of (priority, data) there, arrays here
            q = chart.s[chart.slots[f"{m.name}::q"]]
            got[m.n_key] = len(q)
            f = key.rsplit("::q", 1)[1]
            got[key] = ("::qp", [p for p, _v in q]) if f == "p" else \
                ("::q", [v[m.fields.index(f)] for _p, v in q])
        values.append(got)
    return values, outputs, -1


def lane_messages(model: ChartModel, lanes: Sequence[Sequence[Step]]) -> dict[str, Any]:
    """Per input message, per lane, per tick: the messages arriving before the tick."""
    return {d.name: [[list(s.messages.get(d.name, [])) for s in lane] for lane in lanes]
            for d in model.inputs if d.message is not None}


def _batch(model: ChartModel, lanes: Sequence[Sequence[Step]], seeds: Sequence[int]
           ) -> tuple[list[dict[str, Any]], str | None]:
    batch = BatchChart(model, len(lanes), seeds=list(seeds))
    out: list[dict[str, Any]] = []
    inputs, events = lane_arrays(model, lanes)
    msgs = lane_messages(model, lanes)
    for k in range(len(lanes[0])):
        try:
            out.append(batch.step({n: v[:, k] for n, v in inputs.items()},
                                  {e: v[:, k] for e, v in events.items()},
                                  {n: [lane[k] for lane in v] for n, v in msgs.items()}))
        except ChartRuntimeError as exc:
            return out, str(exc)
    return out, None


def check_compiled(model: ChartModel, lanes: Sequence[Sequence[Step]],
                   seeds: Sequence[int]) -> ChartRun:
    """Run ``lanes`` on the compiled harness, the IR-scalar path and the batch engine and
    assert they agree (see the module's docstring)."""
    lanes = [[s for s in lane if not s.reset] for lane in lanes]
    ticks = len(lanes[0])
    inputs, events = lane_arrays(model, lanes)
    run = run_chart(model, ticks, len(lanes), inputs, events, seeds,
                    messages=lane_messages(model, lanes))
    COMPARED[0] += 1
    lay = run.layout
    for i, (steps, seed) in enumerate(zip(lanes, seeds, strict=True)):
        want, _outs, err = _ir_scalar(model, steps, seed, run)
        assert run.faults[i] == err, f"lane {i}: compiled fault at {run.faults[i]}, ir {err}"
        for k, w in enumerate(want):
            at = f"lane {i} tick {k}"
            for key, v in w.items():
                if key == "::draws":
                    assert list(run.draws()[i, k]) == v, f"{at}: draws"
                elif key == "":
                    assert run.ints[i, k, 0] == v, f"{at}: chart tick"
                elif isinstance(v, tuple):  # a queue's field, in departure order
                    g = run.value(key)[i, k][:len(v[1])]
                    assert g.tolist() == v[1], f"{at}: {key} = {g}, want {v[1]}"
                elif key in lay.arrays:
                    g = run.value(key)[i, k]
                    assert np.array_equal(g, v) and g.dtype == np.asarray(v).dtype, (
                        f"{at}: {key} = {g}, want {v}")
                else:
                    g = run.value(key)[i, k]
                    same = (g == v and type(g.item()) is type(v)) or (g != g and v != v)
                    if isinstance(v, float):
                        same = same and np.float64(v).tobytes() == np.float64(g).tobytes()
                    assert same, f"{at}: {key} = {g!r}, want {v!r}"
    got_b, err_b = _batch(model, lanes, seeds)
    assert (err_b is None) == (run.error is None), f"batch error {err_b}, compiled {run.error}"
    assert err_b == run.error
    for k, outs in enumerate(got_b):
        for name, v in outs.items():
            d = model.datum(name)
            if d.dtype in ("packet", "enum") or d.is_array:
                continue
            for i in range(len(lanes)):
                assert _item(v, i) == run.value(name)[i, k], f"batch lane {i} tick {k}: {name}"
    return run


def seeded_steps(model: ChartModel, seed: int, lanes: int = 3, ticks: int = 14,
                 messages: bool = False) -> list[list[Step]]:
    """Random values of every scalar input and random input events per lane and tick (numpy
    seed ``seed``), and with ``messages`` 0-3 messages per input message and tick."""
    rng = np.random.default_rng(seed)
    out: list[list[Step]] = []
    for _ in range(lanes):
        steps = []
        for k in range(ticks):
            inputs: dict[str, object] = {}
            msgs: dict[str, list[object]] = {}
            for d in model.inputs:
                if d.message is not None:
                    if messages:
                        n = int(rng.integers(0, 4))
                        msgs[d.name] = [(float(rng.integers(-4, 9)), k * 1.0,
                                         int(rng.integers(50)), True) if d.dtype == "packet"
                                        else int(rng.integers(-2, 8)) for _ in range(n)]
                elif not (d.is_array or d.dtype in ("packet", "enum")):
                    kind = d.kind_of(d.name)
                    inputs[d.name] = (bool(rng.integers(2)) if kind == "bool" else
                                      int(rng.integers(-1, 4)) if kind == "int" else
                                      float(rng.integers(-4, 8)) / 2)
            events = tuple(e for e in model.events if rng.random() < 0.4)
            steps.append(Step(inputs, events, messages=msgs))
        out.append(steps)
    return out
