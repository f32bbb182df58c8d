"""Each diagram block as lines of the lane function (:mod:`.kernel`), with the arrays it owns.

The lines are the scalar form of the block's numpy ``output``/``update`` (same operations in the
same order). Block state that a result needs after the run (cost sums, probe tables, chart
storage) lives in arrays allocated here, so that :mod:`.run` can hand them back to the Python
block objects and reuse their result code (``CostAccumulator.result``, ``LinkProbe.counts``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...analysis.cost import CostAccumulator, QuadratureGrid
from ...blocks.base import Block, RunContext
from ...blocks.basic import Collect, Packetize, Step, Sum, Unpack, Wire
from ...blocks.chartblock import ChartBlock
from ...blocks.control import DENSE_POINTS, CostBlock, PIBlock, PlantBlock
from ...blocks.pi import ContinuousPI, DiscretePI
from ...blocks.probe import RING, LinkProbe
from ...chart.lower import lower
from ..compiled import CompiledChart
from ..ir_scalar import IRScalarChart
from ..random import stream_key
from .blocks_messages import declare_hits, extra_arrays, message_inputs, stamp_outputs
from .cache import remember
from .chart_module import chart_module
from .codegen import ChartSource, JitUnsupported
from .codegen_events import event_flag_lines
from .kernel import KernelSource, _hit
from .layout import NP_KIND, Layout, Names, layout_of

Finish = Callable[[], None]


def declare_outputs(ks: KernelSource, b: Block) -> None:
    """The signals block ``b`` produces, with their values before its first output."""
    lanes = ks.lanes
    for port, sid in zip(b.outputs, b.out_ids, strict=True):
        if port.kind == "value":
            initial = b.initial if isinstance(b, Step | Unpack) else 0.0
            dtype: Any = np.float64
            if isinstance(b, ChartBlock):
                kind = b.model.datum(port.name).kind_of(port.name)
                dtype, initial = NP_KIND[kind], 0
            ks.value(sid, initial, dtype)
        elif port.kind == "packet":
            ks.packet(sid)
        elif port.kind == "frame":
            w = port.width
            ks.frame(sid, (np.zeros((lanes, w)), np.zeros((lanes, w)),
                           np.zeros((lanes, w), dtype=np.int64), np.zeros((lanes, w), dtype=bool)))
        else:
            ks.dense(sid, port.width)
    if isinstance(b, ChartBlock):
        declare_hits(ks, b)


def emit_block(ks: KernelSource, b: Block, ctx: RunContext) -> Finish | None:
    """Append block ``b``'s lines to ``ks``; returns what to do after the run, if anything."""
    out: list[str] = []
    upd: list[str] = []
    fin: Finish | None = None
    if isinstance(b, Step):
        v = ks.get(b.out_ids[0])
        out = [f"if k == {int(b.tick)}:", f"    {v} = {float(b.final)!r}"]
    elif isinstance(b, Sum):
        v = ks.get(b.out_ids[0])
        ins = [ks.get(i) for i in b.in_ids]
        if b.signs == (1.0, -1.0):
            out = [f"{v} = float({ins[0]}) - float({ins[1]})"]
        else:
            out = [f"{v} = 0.0"] + [f"{v} = {v} + ({sg!r} * float({x}))"
                                    for sg, x in zip(b.signs, ins, strict=True)]
    elif isinstance(b, Packetize):
        p = ks.get(b.out_ids[0])
        cnt = ks.tmp("cnt")
        ks.init.append(f"{cnt} = 0")
        out = [f"{p[0]} = float({ks.get(b.in_ids[0])})", f"{p[1]} = k * {ctx.base_step!r}",
               f"{p[2]} = {cnt}", f"{p[3]} = True", f"{cnt} += 1"]
    elif isinstance(b, Unpack):
        v = ks.get(b.out_ids[0])
        p = ks.get(b.in_ids[0])
        out = [f"if {p[3]}:", f"    {v} = {p[0]}"]
    elif isinstance(b, Wire):
        p = ks.get(b.out_ids[0])
        src = ks.get(b.in_ids[0])
        out = [f"{d} = {s}" for d, s in zip(p, src, strict=True)]
    elif isinstance(b, Collect):
        out, upd, fin = _collect(ks, b)
    elif isinstance(b, PlantBlock):
        out, upd = _plant(ks, b)
    elif isinstance(b, PIBlock):
        out, upd = _pi(ks, b, ctx)
    elif isinstance(b, CostBlock):
        upd, fin = _cost(ks, b, ctx)
    elif isinstance(b, LinkProbe):
        out, fin = _probe(ks, b, ctx)
    elif isinstance(b, ChartBlock):
        out, fin = _chart(ks, b, ctx)
    else:
        raise JitUnsupported(f"the compiled engine does not support block '{b.name}' of type "
                             f"{b.type_name}; use --engine batch")
    ks.due(b, out, ks.out)
    ks.due(b, upd, ks.upd)
    return fin


def _collect(ks: KernelSource, b: Collect) -> tuple[list[str], list[str], Finish]:
    lanes, w = ks.lanes, b.width
    f = ks.get(b.out_ids[0])
    overflow = np.zeros(lanes, dtype=np.int64)
    ovf = ks.lane(overflow)
    cnt = ks.tmp("cnt")
    ks.init.append(f"{cnt} = 0")
    src = ks.get(b.in_ids[0])
    kind = ks.sig[b.in_ids[0]][0]

    def put(ix: str, pad: str) -> list[str]:
        return [f"{pad}if {cnt} < {w}:"] + [f"{pad}    {f[i]}[{cnt}] = {src[i]}{ix}"
                                             for i in range(4)] + \
            [f"{pad}    {cnt} += 1", f"{pad}else:", f"{pad}    {ovf} += 1"]
    if kind == "packet":
        out = [f"if {src[3]}:"] + put("", "    ")
    else:
        j = ks.tmp("j")
        out = [f"for {j} in range(len({src[3]})):", f"    if {src[3]}[{j}]:"] + \
            put(f"[{j}]", "        ")
    reset = f"k >= {b.phase} and (k - {b.phase}) % {b.every} == 0"
    jr = ks.tmp("j")
    upd = [f"if {reset}:", f"    for {jr} in range({w}):", f"        {f[3]}[{jr}] = False",
           f"    {cnt} = 0"]

    def finish() -> None:
        b.overflow = overflow
    return out, upd, finish


def _plant(ks: KernelSource, b: PlantBlock) -> tuple[list[str], list[str]]:
    pl = b.plant
    y, dense = ks.get(b.out_ids[0]), ks.get(b.out_ids[1])
    state = pl.reset(ks.lanes)
    nd = pl.delay_steps
    c, cphi, cgam = ks.arg(pl.c.copy()), ks.arg(pl._cphi.copy()), ks.arg(pl._cgam.copy())
    cols, bd = ks.arg(pl._ad_cols.copy()), ks.arg(np.asarray(pl.bd, dtype=np.float64).copy())
    dd = ks.arg(np.array([pl.d]))
    x, xn, buf, head = ks.tmp("x"), ks.tmp("xn"), ks.tmp("buf"), ks.tmp("head")
    n = pl.n_states
    ks.init += [f"{x} = np.zeros({n})", f"{xn} = np.zeros({n})", f"{head} = 0",
                f"{buf} = np.full({max(nd, 1)}, {float(state.buffer.flat[0]) if nd else 0.0!r})"]
    u_now = ks.get(b.in_ids[0])
    applied = f"{buf}[{head}]" if nd else f"float({u_now})"
    out = [f"{y} = {x}[0] * {c}[0]"] + [f"{y} = {y} + {x}[{i}] * {c}[{i}]" for i in range(1, n)]
    out += [f"if {dd}[0] != 0.0:", f"    {y} = {y} + {applied} * {dd}[0]"]
    j = ks.tmp("j")
    out += [f"for {j} in range({DENSE_POINTS}):", f"    {dense}[{j}] = {x}[0] * {cphi}[0, {j}]"]
    out += [f"    {dense}[{j}] += {x}[{i}] * {cphi}[{i}, {j}]" for i in range(1, n)]
    out += [f"    {dense}[{j}] += {applied} * {cgam}[{j}]"]
    upd = [f"for {j} in range({n}):", f"    {xn}[{j}] = {x}[0] * {cols}[0, {j}]"]
    upd += [f"    {xn}[{j}] += {x}[{i}] * {cols}[{i}, {j}]" for i in range(1, n)]
    upd += [f"    {xn}[{j}] += {applied} * {bd}[{j}]", f"for {j} in range({n}):",
            f"    {x}[{j}] = {xn}[{j}]"]
    if nd:
        upd += [f"{buf}[{head}] = float({u_now})", f"{head} += 1",
                f"if {head} == {nd}:", f"    {head} = 0"]
    return out, upd


def _pi(ks: KernelSource, b: PIBlock, ctx: RunContext) -> tuple[list[str], list[str]]:
    lanes = ks.lanes
    kp = np.broadcast_to(np.asarray(b.kp, dtype=np.float64), (lanes,)).copy()
    ki = np.broadcast_to(np.asarray(b.ki, dtype=np.float64), (lanes,)).copy()
    if b.form == "discrete":
        ref: ContinuousPI | DiscretePI = DiscretePI(kp, ki, ctx.base_step, b.period_s)
    else:
        ref = ContinuousPI(kp, ki, ctx.base_step)
    akp, aki = ks.lane(ref.kp), ks.lane(ref.ki)
    u, dense = ks.get(b.out_ids[0]), ks.get(b.out_ids[1])
    e = ks.get(b.in_ids[0])
    integ, j = ks.tmp("integ"), ks.tmp("j")
    ks.init.append(f"{integ} = 0.0")
    if isinstance(ref, DiscretePI):
        held = ks.tmp("held")
        ks.init.append(f"{held} = 0.0")
        sample = f"k % {ref.period_ticks} == {ref.phase}"
        out = [f"if {sample}:", f"    {u} = {akp} * float({e}) + {integ}", "else:",
               f"    {u} = {held}", f"for {j} in range({DENSE_POINTS}):", f"    {dense}[{j}] = {u}"]
        upd = [f"if {sample}:", f"    {held} = {akp} * float({e}) + {integ}",
               f"    {integ} = {integ} + ({aki} * float({e})) * {ref.ts!r}"]
        return out, upd
    taus = ks.arg(np.asarray(ref._taus, dtype=np.float64).copy())
    slope = ks.tmp("slope")
    out = [f"{u} = {akp} * float({e}) + {integ}", f"{slope} = {aki} * float({e})",
           f"for {j} in range({DENSE_POINTS}):", f"    {dense}[{j}] = {slope} * {taus}[{j}] + {u}"]
    upd = [f"{integ} = {integ} + ({aki} * float({e})) * {ref.h!r}"]
    return out, upd


def _cost(ks: KernelSource, b: CostBlock, ctx: RunContext) -> tuple[list[str], Finish]:
    grid = QuadratureGrid.lobatto(DENSE_POINTS)
    acc = CostAccumulator(ks.lanes, ctx.base_step, grid, b.w1, b.w2, b.horizon)
    if acc._partial_theta > 0.0:
        raise JitUnsupported("the compiled engine does not support a cost horizon that is not a "
                             "whole number of base steps; use --engine batch")
    nodes, direct = ks.arg(acc._nodes), ks.arg(acc._direct)
    g = [ks.arg(np.ascontiguousarray(a)) for a in (grid.s_nodes, grid.interp, grid.prim,
                                                    grid.prim_t)]
    e = ks.tmp("e")
    ks.init.append(f"{e} = np.zeros({grid.m})")
    r, y, u = (ks.get(i) for i in b.in_ids)
    k_full = acc._k_full
    steps = sum(1 for k in range(ctx.ticks) if k_full is None or k < k_full)
    kf = ks.arg(np.array([-1 if k_full is None else k_full], dtype=np.int64))
    nv, dv = ks.tmp("nodes"), ks.tmp("direct")
    ks.init += [f"{nv} = {nodes}[ln]", f"{dv} = {direct}[ln]"]
    upd = [f"if {kf}[0] < 0 or k < {kf}[0]:"] + ["    " + x for x in _cost_lines(
        ks, grid.m, f"float({r})", str(y), str(u), nv, dv, e, ctx.base_step, g)]

    def finish() -> None:
        b.acc = acc
        acc._steps = steps
    return upd, finish


def _cost_lines(ks: KernelSource, m: int, r: str, y: str, u: str, nodes: str, direct: str,
                e: str, h: float, grid: list[str]) -> list[str]:
    """One full base step of :meth:`CostAccumulator._full_step` for one lane, written into the
    lane loop (a call of a compiled function would count references to each array it passes,
    every tick: two atomic operations each, more than the step's own work); the quadrature of a
    sign change (``blocks_rt.abs_moments``) is a call, made only at such a step."""
    j, cross, fk, a, ia, it = (ks.tmp(x) for x in ("j", "cross", "fk", "ab", "iabs", "ith"))
    return [f"for {j} in range({m}):", f"    {e}[{j}] = {r} - {y}[{j}]", f"{cross} = False",
            f"for {j} in range({m - 1}):", f"    if {e}[{j} + 1] * {e}[{j}] <= 0.0:",
            f"        {cross} = True", f"{fk} = float(k)", f"if {cross}:",
            f"    {ia}, {it} = abs_moments({e}, 1.0, {', '.join(grid)})",
            f"    {direct}[0] += {h!r} * {ia}",
            f"    {direct}[1] += ({h!r} * {h!r}) * ({fk} * {ia} + {it})",
            f"for {j} in range({m}):", f"    {a} = abs({e}[{j}])", f"    if {cross}:",
            f"        {nodes}[0, {j}] += 0.0", f"        {nodes}[1, {j}] += 0.0", "    else:",
            f"        {nodes}[0, {j}] += {a}", f"        {nodes}[1, {j}] += {a} * {fk}",
            f"    {nodes}[2, {j}] += {e}[{j}] * {e}[{j}]",
            f"    {nodes}[3, {j}] += {u}[{j}] * {u}[{j}]"]


@dataclass(frozen=True)
class _Marks:
    """The recording of a packet a probe sees first at ``level`` (:meth:`LinkProbe._new` for one
    lane, written out for the reason of :func:`_cost_lines`), on the lane's views of its
    tables."""

    level: int
    tag: str
    left0: str
    table: str
    kept: str
    hist: str
    do_hist: bool

    def lines(self, seq: str) -> list[str]:
        slot = f"({seq} % {RING})"
        out = [f"{self.tag}[{slot}] = {seq}"]
        if self.level == 1:
            out.append(f"{self.left0}[{slot}] = k")
        out += [f"if {self.kept} and 0 <= {seq} < {self.table}.shape[0]:",
                f"    {self.table}[{seq}] = k"]
        if self.do_hist:
            d = f"(k - {self.left0}[{slot}])"
            out += [f"if 0 <= {d} < {self.hist}.shape[0]:", f"    {self.hist}[{d}] += 1"]
        return out


def _probe(ks: KernelSource, b: LinkProbe, ctx: RunContext) -> tuple[list[str], Finish]:
    b.start(ctx, [])
    s = len(b.stages)
    hist = np.zeros((ks.threads, b.max_delay + 1), dtype=np.int64)  # a row per thread
    rows = max(1, b.keep)  # lanes >= keep write nowhere, but need a row to name
    sent_t = np.full((rows, b.n), -1, dtype=np.int64)
    seen_t = np.full((s, rows, b.n), -1, dtype=np.int64)
    tag, left0, count = ks.arg(b.tag), ks.arg(b.left0), ks.arg(b.count)
    late, ah = ks.lane(b.late), ks.arg(hist)
    ks.per_thread.append(len(ks.arrays) - 1)
    sent, seen, keep = ks.arg(sent_t), ks.arg(seen_t), ks.arg(np.array([b.keep]))
    kept = ks.tmp("kept")
    ks.init.append(f"{kept} = ln < {keep}[0]")
    row = f"min(ln, {sent}.shape[0] - 1)"
    scratch: dict[int, str] = {}
    out: list[str] = []
    hist_row, left_row = ks.tmp("hist"), ks.tmp("left")
    ks.init += [f"{hist_row} = {ah}[0]", f"{left_row} = {left0}[ln]"]
    for level, (sid, rate) in enumerate(zip(b.in_ids, b.rates, strict=True)):
        table, tg = ks.tmp("table"), ks.tmp("tag")
        ks.init += [f"{table} = {sent}[{row}]" if level == 0 else
                    f"{table} = {seen}[{level - 1}, {row}]", f"{tg} = {tag}[{level}, ln]"]
        kind = ks.sig[sid][0]
        src = ks.get(sid)
        marks = _Marks(level, tg, left_row, table, kept, hist_row, level == 2)
        n = ks.tmp("new")
        if kind == "packet":  # one packet: new unless invalid or its slot holds it already
            body = [f"{n} = 0", f"if {src[3]} and {tg}[{src[2]} % {RING}] != {src[2]}:",
                    f"    {n} = 1"] + ["    " + x for x in marks.lines(src[2])]
        else:  # a frame: every packet judged against the tags before any is recorded
            if level not in scratch:
                scratch[level] = ks.tmp("scr")
                ks.init.append(f"{scratch[level]} = np.zeros(len({src[3]}), dtype=np.bool_)")
            new, j = scratch[level], ks.tmp("j")
            body = [f"{n} = 0", f"for {j} in range(len({src[3]})):",
                    f"    {new}[{j}] = {src[3]}[{j}] and {tg}[{src[2]}[{j}] % {RING}] != "
                    f"{src[2]}[{j}]", f"for {j} in range(len({src[3]})):", f"    if {new}[{j}]:"]
            body += ["        " + x for x in marks.lines(f"{src[2]}[{j}]")] + \
                [f"        {n} += 1"]
        body.append(f"{count}[{level}, ln] += {n}")
        if level == s - 1 and s >= 2 and level >= 1:
            body.append(f"{late} += {n}")
        cond = _hit(rate)
        out += ([f"if {cond}:"] + ["    " + x for x in body]) if cond not in ("", "True") \
            else body
    if s >= 2:
        cond = _hit(b.rates[s])
        reset = f"{late} = 0"
        out += [f"if {cond}:", "    " + reset] if cond not in ("", "True") else [reset]

    def finish() -> None:
        b.hist = hist.sum(axis=0)
        b.sent, b.seen = sent_t[:b.keep].copy(), seen_t[:, :b.keep].copy()
    return out, finish


def chart_storage(b: ChartBlock, lay: Layout, ctx: RunContext) -> list[np.ndarray]:
    """The lanes' initial storage of chart block ``b``: D, I, the arrays, the stream keys."""
    offset = b.sample.offset * ctx.base_step
    lanes = ctx.lanes
    memo = (id(b.model), repr(sorted(b.params.items())), b.name, offset)
    rows = remember(_ROWS, memo, b.model, lambda: _initial_rows(b, lay, offset))
    out = [np.tile(row, (lanes, 1)) for row in rows]
    out.append(np.array([stream_key(seed, b.name) for seed in ctx.seeds], dtype=np.uint64))
    return out


_ROWS: dict[tuple[Any, ...], tuple[object, list[np.ndarray]]] = {}


def _initial_rows(b: ChartBlock, lay: Layout, offset: float) -> list[np.ndarray]:
    return initial_rows(b.compiled, b.params, b.name, lay, offset)


def initial_rows(compiled: CompiledChart, params: Mapping[str, Any], name: str, lay: Layout,
                 offset: float) -> list[np.ndarray]:
    """One lane's initial storage (D, I, the arrays), as the IR-scalar path sets it up."""
    compiled.check_work(compiled.resolve_params(params))
    one = IRScalarChart(compiled.model, params, seed=0, name=name, offset=offset)
    s, slots = one.s, one.slots
    d_row = np.zeros(lay.n_dbl)
    i_row = np.zeros(lay.n_ints, dtype=np.int64)
    d_row[0] = offset
    for key, i in lay.dbl.items():
        if key:
            d_row[i] = float(s[slots[key]])
    for key, i in lay.ints.items():
        if key:
            i_row[i] = int(s[slots[key]])
    i_row[lay.occ_at::2] = -1
    out = [d_row, i_row]
    extra = extra_arrays(one, lay)  # queues, array locals
    for key, i in lay.arrays.items():
        got, base = extra.get(key), key.rsplit("::", 1)[0]
        v = s[slots[key]] if key in slots.index else None  # (queues: not IR-scalar keys)
        if v is not None and np.ndim(v) == 0 and base in lay.arrays:  # a snapshot of an array
            kind = NP_KIND[lay.array_kinds[i]]
            got = np.full(np.shape(s[slots[base]]), v, dtype=kind)  # (of its size)
        out.append(got if got is not None else
                   np.asarray(v, dtype=NP_KIND[lay.array_kinds[i]]).copy())
    return out


def _copy(ks: KernelSource, dst: str, src: str) -> list[str]:
    """``dst[:] = src`` of two 1-D arrays as a loop (a slice assignment makes a view, whose
    reference count costs more than the copy of a frame); the widths are checked once."""
    j = ks.tmp("j")
    check = f"if len({dst}) != len({src}):"
    if check not in ks.init:
        ks.init += [check, "    raise LaneFault('frame widths differ')"]
    return [f"for {j} in range(len({dst})):", f"    {dst}[{j}] = {src}[{j}]"]


def charts_inline() -> bool:
    """Whether chart ticks are written into the lane function (``$NCS_FSM_JIT_CHARTS=inline``)
    or compiled in modules of their own and inlined by LLVM where called (``module``, the
    default): measured on the paper loop, both run at the same speed and ``module`` compiles in
    half the time, each chart once (see docs/engine-semantics.md)."""
    return os.environ.get("NCS_FSM_JIT_CHARTS", "module") == "inline"


_INLINE: dict[tuple[Any, ...], tuple[object, ChartSource]] = {}


def _tick_lines(ks: KernelSource, b: ChartBlock, names: Names) -> list[str]:
    """The lines of the lane function that tick chart block ``b`` on its storage ``names``."""
    if not charts_inline():
        return [f"{ks.chart(chart_module(b.model))}({names.args})"]
    at = len(ks.chart_funcs)  # generated once per model, position and names
    cs = remember(_INLINE, (id(b.model), at, names), b.model,
                  lambda: ChartSource(b.model, f"q{at}_", names))
    ks.chart_funcs.append(cs.source())
    return cs.lines


def _chart(ks: KernelSource, b: ChartBlock, ctx: RunContext) -> tuple[list[str], Finish | None]:
    lay = layout_of(b.model, lower(b.model))
    arrays = chart_storage(b, lay, ctx)
    views = [ks.tmp("c") for _ in arrays[:-1]]
    key = ks.tmp("ck")
    for v, a in zip(views, arrays[:-1], strict=True):
        ks.init.append(f"{v} = {ks.lane(a)}")
    ks.init.append(f"{key} = {ks.lane(arrays[-1])}")
    cD, cI, cA = views[0], views[1], views[2:]
    names = Names(cD, cI, tuple(cA), key)
    tick = _tick_lines(ks, b, names)

    def slot(k: str) -> str:
        return lay.ref(k, names)

    def read(k: str) -> str:
        return lay.read(k, names)

    out: list[str] = []
    present: dict[str, str] = {}  # an input event is present where its value is not 0
    for port, sid in zip(b.inputs, b.in_ids, strict=True):
        if port.kind == "message":  # enqueued below
            continue
        src = ks.get(sid)
        if port.name in lay.events:
            present[port.name] = f"{src} != 0"
            continue
        d = b.model.datum(port.name)
        if port.kind == "value":
            kind = d.kind_of(port.name)
            conv = {"double": "float", "int": "int", "bool": "bool"}[kind]
            v = f"{conv}({src})"
            out.append(f"{slot(port.name)} = {'int(' + v + ')' if kind == 'bool' else v}")
        elif port.kind == "packet":
            for k, x, conv in zip(d.keys(), src, ("float", "float", "int", "int"), strict=True):
                out.append(f"{slot(k)} = {conv}({x})")
        else:
            for k, x in zip(d.keys(), src, strict=True):
                out += _copy(ks, slot(k), x)
    out.extend(event_flag_lines(lay, cI, present))
    out.extend(message_inputs(ks, b, lay, names))
    out.extend(tick)
    init: list[str] = []
    for port, sid in zip(b.outputs, b.out_ids, strict=True):
        d = b.model.datum(port.name)
        if port.kind == "value":
            v = ks.get(sid)
            init.append(f"{v} = {read(port.name)}")
            out.append(f"{v} = {read(port.name)}")
        elif port.kind == "packet":
            p = ks.get(sid)
            for name, k in zip(p, d.keys(), strict=True):
                init.append(f"{name} = {read(k)}")
                out.append(f"{name} = {read(k)}")
        else:
            f = ks.get(sid)
            for name, k in zip(f, d.keys(), strict=True):
                if arrays[2 + lay.arrays[k]].shape[1] == port.width:  # the storage itself:
                    init.append(f"{name} = {slot(k)}")  # it changes only as the chart ticks
                else:
                    init += _copy(ks, name, slot(k))  # which faults (widths differ)
                    out += _copy(ks, name, slot(k))
    ks.init.extend(init)
    return out + stamp_outputs(ks, b), None
