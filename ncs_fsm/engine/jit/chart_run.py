"""One chart on its own in compiled code: the test harness of the compiled chart generator.

:func:`run_chart` compiles a chart (the same :class:`~.codegen.ChartSource` the diagram's lane
function places, here inside a lane function of its own) and runs it for ``ticks`` ticks on
``lanes`` lanes, with per-tick inputs and input events, and returns what the chart held after
every tick: each storage key's value (data, outputs, output events' counts, state counters,
region keys, the lowering's own keys) and the random draw table. The compiled engine records no
chart trace (no action or fired labels), so that is what the tests compare with the IR-scalar
path and the batch engine, bit for bit::

    run = run_chart(model, ticks=20, lanes=3, seeds=[1, 2, 3],
                    inputs={"u": u},            # (lanes, ticks) or (ticks,) per input key
                    events={"go": present})     # bool (lanes, ticks) per input event
    run.value("x")      # (lanes, ticks): x after each tick (bool as bool, enum as its index)
    run.faults          # (lanes,): the tick a lane's run-time error stopped it, -1 if none
    run.error           # the batch engine's message of that error (None if no lane failed)

Input messages are ``messages={"M": per_lane}``, per lane and tick the list arriving before
the tick (:mod:`.chart_run_messages`). An input not given keeps its initial value (as a chart
whose input is never written). A packet
input is given as its four fields (value, stamp, seq, valid), each as a scalar input is; an
array input as ``(lanes, ticks, n)``. A lane that faults in compiled code (:class:`~.runtime.
LaneFault`) stops there; the others run on; the chart then runs on the batch engine with the
same inputs, whose error message is ``error`` (every engine words it alike). Should the batch
engine run through where compiled code faulted, that is a bug: :func:`run_chart` raises
``RuntimeError``. Generated code is cached on disk like the diagram's (:mod:`.cache`), so a
chart compiles once per machine (a chart that broadcasts too: :mod:`.codegen_broadcast`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...chart.model import ChartModel
from ..compiled import CompiledChart
from ..failures import ChartRuntimeError
from .blocks import initial_rows
from .cache import load_module
from .chart_module import HEADER
from .chart_run_messages import message_arrays, message_lines
from .codegen import ChartSource
from .layout import NP_KIND, Layout

__all__ = ["ChartRun", "chart_source", "run_chart"]


@dataclass(frozen=True)
class ChartRun:
    """What :func:`run_chart` recorded: ``dbl``/``ints`` are the double and int storage rows
    after every tick (``(lanes, ticks, n)``, positions by ``layout``), ``arrays`` one
    ``(lanes, ticks, n)`` record per array key, ``faults`` the tick at which each lane's
    run-time error stopped it (-1: none), ``error`` the batch engine's message of it."""

    model: ChartModel
    layout: Layout
    dbl: np.ndarray
    ints: np.ndarray
    arrays: tuple[np.ndarray, ...]
    faults: np.ndarray
    error: str | None

    def value(self, key: str) -> np.ndarray:
        """Storage key ``key`` after every tick: ``(lanes, ticks)``, or ``(lanes, ticks, n)``
        for an array (bool keys as bool, enums as their index)."""
        lay = self.layout
        if key in lay.dbl:
            return self.dbl[:, :, lay.dbl[key]]
        if key in lay.ints:
            v = self.ints[:, :, lay.ints[key]]
            return v != 0 if key in lay.bools else v
        return self.arrays[lay.arrays[key]]

    def draws(self) -> np.ndarray:
        """The per-site draw table after every tick: ``(lanes, ticks, 2 * sites)``, (last tick,
        occurrences) per call site."""
        return self.ints[:, :, self.layout.occ_at:]

    def outputs(self) -> dict[str, np.ndarray]:
        """Every output datum key (output events included) after every tick."""
        return {k: self.value(k) for d in self.model.outputs for k in d.keys()}


def chart_source(model: ChartModel) -> tuple[str, Layout, list[tuple[str, str, int]]]:
    """The module text of ``model``'s lane function ``run_chart``, its layout and its inputs
    (datum, storage ``D``/``I``/``A``, index) per storage key (a packet's four fields in
    order), input-event flags last (storage ``E``)."""
    cs = ChartSource(model, "q0_")
    lay = cs.lay
    nm = cs.generic
    ins: list[tuple[str, str, int]] = []
    for d in model.inputs:
        if d.message is not None:
            continue
        for k in d.keys():
            where = "A" if k in lay.arrays else "D" if k in lay.dbl else "I"
            ins.append((d.name, where, {"A": lay.arrays, "D": lay.dbl, "I": lay.ints}[where][k]))
    ins += [(e, "E", i) for e, i in lay.events.items()]
    msgs = [d.name for d in model.inputs if d.message is not None]
    ins += [(m, "M", i) for i, m in enumerate(msgs)]
    na = len(lay.array_kinds)
    store = [f"AL{i}" for i in range(na)]
    xa = [f"XA{j}" for j in range(sum(where == "A" for _n, where, _i in ins))]
    ra = [f"RA{i}" for i in range(na)]
    xm = [f"X{x}{i}" for i in range(len(msgs)) for x in ("M", "N")]
    params = ", ".join(["lo", "hi", "T", "DL", "IL", *store, "KL", "XD", "XI", *xa, *xm, "RD",
                        "RI", *ra, "DONE"])
    body = ["    for ln in range(lo, hi):", f"        {nm.D} = DL[ln]", f"        {nm.I} = IL[ln]"]
    body += [f"        {a} = AL{i}[ln]" for i, a in enumerate(nm.A)]
    body += [f"        {nm.key} = KL[ln]", "        for k in range(T):"]
    nd = ni = na_in = 0
    for _key, where, i in ins:
        if where == "M":  # input messages: message_lines
            continue
        if where == "D":
            body.append(f"            {nm.D}[{i}] = XD[ln, k, {nd}]")
            nd += 1
        elif where == "A":
            body.append(f"            {nm.A[i]}[:] = XA{na_in}[ln, k]")
            na_in += 1
        else:
            body.append(f"            {nm.I}[{i}] = XI[ln, k, {ni}]")
            ni += 1
    body += ["            " + x for x in message_lines(cs, msgs)]
    body += ["            " + x for x in cs.lines]
    body += [f"            RD[ln, k, :] = {nm.D}", f"            RI[ln, k, :] = {nm.I}"]
    body += [f"            RA{i}[ln, k, :] = {a}" for i, a in enumerate(nm.A)]
    body += ["            DONE[ln] = k + 1", "    return 0"]
    text = (HEADER + "\n\n" + cs.source() + "\n\n@njit(**JIT)\ndef run_chart(" + params
            + "):\n" + "\n".join(body) + "\n")
    return text, lay, ins


def _per_tick(v: Any, lanes: int, ticks: int, name: str) -> np.ndarray:
    """``v`` as ``(lanes, ticks, ...)``: one value, one per tick, or one per lane and tick."""
    a = np.asarray(v)
    if a.ndim == 0:
        a = np.broadcast_to(a, (lanes, ticks))
    elif a.ndim == 1 or (a.shape[:2] != (lanes, ticks) and a.shape[0] == ticks):
        a = np.broadcast_to(a, (lanes, *a.shape))
    if a.shape[:2] != (lanes, ticks):
        raise ValueError(f"input '{name}': shape {a.shape}, want ({lanes}, {ticks}, ...)")
    return a


def run_chart(model: ChartModel, ticks: int, lanes: int = 1,
              inputs: Mapping[str, Any] | None = None,
              events: Mapping[str, Any] | None = None, seeds: Sequence[int] | None = None,
              params: Mapping[str, Any] | None = None, name: str | None = None,
              messages: Mapping[str, Any] | None = None) -> ChartRun:
    """Run ``model`` compiled for ``ticks`` ticks on ``lanes`` lanes (see the module's
    docstring); raises :class:`~.codegen.JitUnsupported` naming what it cannot compile."""
    from .runtime import LaneFault  # imports numba

    inputs, events, params = dict(inputs or {}), dict(events or {}), dict(params or {})
    name = name or model.name
    seeds = list(seeds) if seeds is not None else [0] * lanes
    text, lay, ins = chart_source(model)
    for k in [*inputs, *events]:
        if k not in {x[0] for x in ins}:
            raise ValueError(f"chart '{model.name}' has no input (event) '{k}'")
    field: dict[str, int] = {}  # the next field of a packet input
    from ..random import stream_key

    compiled = CompiledChart(model)
    rows = initial_rows(compiled, params, name, lay, 0.0)
    store = [np.tile(r, (lanes, 1)) for r in rows]
    keys = np.array([stream_key(s, name) for s in seeds], dtype=np.uint64)
    xd_cols, xi_cols, xa = [], [], []
    for k, where, i in ins:
        given = inputs.get(k)
        if given is not None and model.datum(k).dtype == "packet":
            field[k] = field.get(k, -1) + 1
            given = given[field[k]]
        if where == "M":
            continue
        if where == "E":
            xi_cols.append(_per_tick(events.get(k, False), lanes, ticks, k).astype(np.int64))
        elif where == "A":
            init = rows[2 + i]
            xa.append(np.ascontiguousarray(_per_tick(given, lanes, ticks, k), init.dtype)
                      if given is not None else
                      np.broadcast_to(init, (lanes, ticks, len(init))).copy())
        else:
            row = rows[0] if where == "D" else rows[1]
            col = _per_tick(given, lanes, ticks, k) if given is not None else \
                np.full((lanes, ticks), row[i])
            if where == "D":
                xd_cols.append(col.astype(np.float64))
            else:
                xi_cols.append((col != 0).astype(np.int64) if k in lay.bools else
                               col.astype(np.int64))
    xd = np.stack(xd_cols, axis=2) if xd_cols else np.zeros((lanes, ticks, 0))
    xi = np.stack(xi_cols, axis=2) if xi_cols else np.zeros((lanes, ticks, 0), dtype=np.int64)
    rd = np.zeros((lanes, ticks, lay.n_dbl))
    ri = np.zeros((lanes, ticks, lay.n_ints), dtype=np.int64)
    ra: list[np.ndarray] = [np.zeros((lanes, ticks, len(rows[2 + i])), dtype=NP_KIND[kind])
          for i, kind in enumerate(lay.array_kinds)]
    done = np.zeros(lanes, dtype=np.int64)
    fn = load_module(text).run_chart
    xm = message_arrays(model, dict(messages or {}), lanes, ticks)
    args = [store[0], store[1], *store[2:], keys, xd, xi, *xa, *xm, rd, ri, *ra, done]
    faults = np.full(lanes, -1, dtype=np.int64)
    lo = 0
    while lo < lanes:
        try:
            fn(lo, lanes, ticks, *args)
            break
        except LaneFault:
            bad = next(ln for ln in range(lo, lanes) if done[ln] < ticks)
            faults[bad] = done[bad]
            lo = bad + 1
    error = None
    if (faults >= 0).any():
        error = _batch_error(compiled, lanes, params, seeds, name, ticks, inputs, events,
                             messages)
        if error is None:
            raise RuntimeError(f"chart '{model.name}': compiled code faulted (lanes "
                               f"{np.flatnonzero(faults >= 0).tolist()}) where the batch "
                               "engine ran through")
    return ChartRun(model, lay, rd, ri, tuple(ra), faults, error)


def _batch_error(compiled: CompiledChart, lanes: int, params: Mapping[str, Any],
                 seeds: Sequence[int], name: str, ticks: int, inputs: Mapping[str, Any],
                 events: Mapping[str, Any], messages: Mapping[str, Any] | None = None
                 ) -> str | None:
    """The batch engine's error on the same run (None if it runs through)."""
    from ..batch import BatchChart

    batch = BatchChart(compiled, lanes, params, list(seeds), name=name)
    model = compiled.model
    ins = {k: [_per_tick(f, lanes, ticks, k) for f in v] if model.datum(k).dtype == "packet"
           else _per_tick(v, lanes, ticks, k) for k, v in inputs.items()}
    evs = {k: _per_tick(v, lanes, ticks, k).astype(bool) for k, v in events.items()}
    try:
        for t in range(ticks):
            if ins:
                batch.set_inputs({k: [f[:, t] for f in v] if isinstance(v, list) else v[:, t]
                                  for k, v in ins.items()})
            if messages:
                batch.enqueue({k: [list(lane[t]) for lane in v] for k, v in messages.items()})
            batch.tick({k: v[:, t] for k, v in evs.items()})
    except ChartRuntimeError as exc:
        return str(exc)
    return None

