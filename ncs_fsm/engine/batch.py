"""The batch tick engine: one chart over L independent lanes in vectorised numpy.

Each chart is compiled from the same :class:`~ncs_fsm.chart.model.ChartModel` and IR as the
interpreted engine (:mod:`.instance`), never rewritten by hand. Data get a leading lane dimension
(scalars ``(L,)``, arrays ``(L, n)``), the active state is an int array of state indices, each
state's temporal counter an int array, conditions become masks and branches masked assignments
(:mod:`.batch_ops`). Lane ``i`` has its own parameters, its own random stream
``stream_key(seeds[i], name)`` and its own per-site occurrence counters, so it reproduces
``ChartInstance(seed=seeds[i], name=name)`` bit for bit.

One tick, per lane, is :class:`~.instance.ChartInstance`'s workflow: the first tick takes the
default transition; later ones increment the active state's counter, test its transitions in
order (a lane fires the first that holds: condition action, exit, transition action, entry),
and lanes where none fired run ``during`` and then the ``on`` actions that hold.

A loop whose ``range()`` bounds differ between lanes, or an array whose size parameter does,
cannot be vectorised: :class:`BatchChartError` names the chart line when the batch is built.

Here: the statement compiler, the compiled chart and the batch itself. Expressions compile in
:mod:`.batch_ops`, the storage layout and user-facing conversions are :mod:`.batch_storage`, the
lane primitives (index checks, loop compaction) :mod:`.batch_lanes`.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..chart.lang import ir
from ..chart.model import PACKET_FIELDS, ChartModel, DataDecl
from ..errors import ParameterError, did_you_mean
from .batch_lanes import (
    NP,
    BatchChartError,
    BatchRuntimeError,
    BFn,
    BStmt,
    col,
    compact,
    dst_index,
    expand,
    labelled,
    lanes_of,
    loop_plan,
    may_return,
    src_index,
    truth_fn,
    uniform_int,
)
from .batch_ops import ExprCompiler
from .batch_storage import (
    LaneSetup,
    initial_storage,
    lane_array,
    lane_events,
    lane_layout,
    lane_params,
    read_datum,
)
from .instance import CompiledChart
from .interp import ChartRuntimeError
from .random import stream_key

__all__ = ["BatchChart", "BatchChartError", "BatchRuntimeError", "CompiledBatchChart"]

_COMPILED: weakref.WeakKeyDictionary[CompiledChart, CompiledBatchChart] = \
    weakref.WeakKeyDictionary()


class BatchCompiler(ExprCompiler):
    """Statements over lanes: a closure returns the mask of lanes that ran ``return``, or None."""

    def block(self, stmts: tuple[ir.Stmt, ...]) -> BStmt:
        fs: list[BStmt] = []
        k = 0
        while k < len(stmts):
            group = _packet_copy(stmts[k:k + 4])
            fs.append(self.copy_packet(group) if group else self.stmt(stmts[k]))
            k += 4 if group else 1
        if not fs:
            return lambda S, m: None
        if len(fs) == 1:
            return fs[0]
        if not may_return(stmts):
            def run(S: list[Any], m: np.ndarray) -> None:
                for f in fs:
                    f(S, m)
            return run

        def run_ret(S: list[Any], m: np.ndarray) -> np.ndarray | None:
            ret = None
            cur = m  # lanes still running this block
            for f in fs:
                r = f(S, cur)
                if r is not None:
                    ret = r if ret is None else ret | r
                    cur = cur & ~r
                    if not np.count_nonzero(cur):
                        break
            return ret
        return run_ret

    def stmt(self, x: ir.Stmt) -> BStmt:
        self.line = x.line
        if isinstance(x, ir.Assign):
            return self.assign(x)
        if isinstance(x, ir.If):
            return self.if_(x)
        if isinstance(x, ir.For):
            return self.for_loop(x)
        if isinstance(x, ir.ExprStmt):
            f = self.expr(x.value)

            def call(S: list[Any], m: np.ndarray) -> None:
                f(S, m)
            return call
        return lambda S, m: m  # Return: every executing lane returns

    def if_(self, x: ir.If) -> BStmt:
        ft = truth_fn(self.expr(x.test), x.test.type.kind)
        fb, fe = self.block(x.body), self.block(x.orelse)
        has_else = bool(x.orelse)
        all_slot, nl = self.sl.all, self.sl.nl

        def if_(S: list[Any], m: np.ndarray) -> np.ndarray | None:
            t = ft(S, m)
            if t.ndim == 0:  # the same in every lane
                return fb(S, m) if t else fe(S, m)
            full, n_lanes = S[all_slot], S[nl]
            mt = m & t
            nt = int(np.count_nonzero(mt))
            r1 = r2 = None
            if nt:  # a branch no lane takes is skipped
                r1 = fb(S, full if nt == n_lanes else mt)
            if has_else:
                nm = n_lanes if m is full else int(np.count_nonzero(m))
                if nm > nt:
                    r2 = fe(S, full if nm - nt == n_lanes else m ^ mt)
            if r1 is None:
                return r2
            return r1 if r2 is None else r1 | r2
        return if_

    def for_loop(self, x: ir.For) -> BStmt:
        v = self.sl[x.var]
        f0, f1, f2 = self.expr(x.start), self.expr(x.stop), self.expr(x.step)
        loop_id = len(self.fors)
        self.fors.append((loop_id, x.line, f0, f1, f2))
        body = self.block(x.body)
        rets = may_return(x.body)
        sl, file, line = self.sl, self.sl.file, x.line
        plan = loop_plan(x, self.func_defs, self.sl, self.data_arrays, self.local_arrays)

        def run(S: list[Any], m: np.ndarray, rng: range) -> np.ndarray | None:
            full = S[sl.all]
            ret = None
            cur = m
            for t, i in enumerate(rng):
                if plan is not None and cur is not full and S[sl.nl] >= S[sl.cfg] \
                        and np.count_nonzero(cur) * 4 <= S[sl.nl]:
                    # few lanes still run: finish the loop on a batch of just those lanes
                    lanes = lanes_of(S, cur, sl)
                    sub = compact(S, lanes, plan, sl)
                    r = run(sub, sub[sl.all], rng[t:])
                    expand(S, sub, lanes, plan, sl)
                    if r is not None:
                        back = np.zeros(S[sl.nl], bool)
                        back[lanes] = r
                        ret = back if ret is None else ret | back
                    return ret
                S[v] = np.int64(i) if cur is full else np.where(cur, np.int64(i), S[v])
                r = body(S, cur)
                if rets and r is not None:
                    ret = r if ret is None else ret | r
                    cur = cur & ~r
                    if not np.count_nonzero(cur):
                        break
            return ret

        def loop(S: list[Any], m: np.ndarray) -> np.ndarray | None:
            b = S[sl.forc].get(loop_id)
            if b is None:  # bounds are constants and parameters: checked once per batch
                b = range(*(uniform_int(f(S, m), file, line) for f in (f0, f1, f2)))
                S[sl.forc][loop_id] = b
            return run(S, m, b)
        return loop

    def assign(self, x: ir.Assign) -> BStmt:
        i = self.sl[x.key]
        fv = self.expr(x.value)
        dtype = NP[x.cast]
        all_slot = self.sl.all
        if x.index is not None:
            return self.store_idx(i, x.key, self.expr(x.index), fv)
        if x.key in self.data_arrays:  # whole-array write, in place as in the interpreted engine
            def fill(S: list[Any], m: np.ndarray) -> None:
                v = col(fv(S, m))
                if m is S[all_slot]:
                    S[i][...] = v
                else:
                    np.copyto(S[i], v, casting="unsafe", where=m[:, None])
            return fill
        if x.key in self.local_arrays:  # an array local holds its own copy
            def copy(S: list[Any], m: np.ndarray) -> None:
                v = np.asarray(fv(S, m), dtype)
                if m is S[all_slot]:
                    S[i] = np.array(v if v.ndim == 2 else np.broadcast_to(col(v), S[i].shape))
                else:
                    S[i] = np.where(m[:, None], v, S[i]).astype(dtype, copy=False)
            return copy

        def store(S: list[Any], m: np.ndarray) -> None:
            v = fv(S, m)
            if m is S[all_slot]:  # a value the same in all lanes stays a numpy scalar
                S[i] = dtype(v) if v.ndim == 0 else np.asarray(v).astype(dtype, copy=False)
            else:
                S[i] = np.where(m, v, S[i]).astype(dtype, copy=False)
        return store

    def store_idx(self, i: int, key: str, fi: BFn, fv: BFn) -> BStmt:
        sl, line = self.sl, self.line

        def store_idx(S: list[Any], m: np.ndarray) -> None:
            a = S[i]
            at = dst_index(S, m, fi(S, m), a.shape[1], key, line, sl)  # checked before fv runs
            if at is not None:
                v = fv(S, m)
                a[at] = v[at[0]] if v.ndim else v
        return store_idx

    def copy_packet(self, group: _PacketCopy) -> BStmt:
        """``p = q[i]``, ``q[i] = p`` or ``q[i] = r[j]`` (four field assignments from the parser)
        as one op: the indices, plain loads or constants, are evaluated and checked once."""
        sl, first, src = self.sl, group.dst[0], group.src[0]
        self.line = line = first.line
        dst = [(sl[a.key], NP[a.cast]) for a in group.dst]
        srcs = [sl[v.key] for v in group.src]
        fdi = self.expr(first.index) if first.index is not None else None
        fsi = self.expr(src.index) if isinstance(src, ir.LoadIdx) else None
        dkey, skey = first.key, src.key

        def copy(S: list[Any], m: np.ndarray) -> None:
            full = m is S[sl.all]
            at = None
            if fdi is not None:
                at = dst_index(S, m, fdi(S, m), S[dst[0][0]].shape[1], dkey, line, sl)
                if at is None:
                    return
                rows = at[0]
            else:
                rows = slice(None) if full else lanes_of(S, m, sl)
            if fsi is None:  # only the rows written are read
                vals = [v[rows] if v.ndim else v for v in (S[k] for k in srcs)]
            else:
                j = src_index(S, m, fsi(S, m), S[srcs[0]].shape[1], skey, line, sl)
                if type(j) is not int:
                    j = j[rows]
                    rows = S[sl.ar] if type(rows) is slice else rows
                vals = [S[k][rows, j] for k in srcs]
            for (d, dt), v in zip(dst, vals, strict=True):
                if at is not None:
                    S[d][at] = v
                elif full:
                    S[d] = np.array(v, dt) if v.ndim else dt(v)
                else:
                    new = np.array(np.broadcast_to(S[d], (S[sl.nl],)), dt)
                    new[rows] = v
                    S[d] = new
        return copy


@dataclass(frozen=True)
class _PacketCopy:
    """The parser's four field assignments of a whole-packet copy, and the loads they copy."""

    dst: tuple[ir.Assign, ...]
    src: tuple[ir.Load | ir.LoadIdx, ...]


def _packet_copy(stmts: tuple[ir.Stmt, ...]) -> _PacketCopy | None:
    """The parser's expansion of a whole-packet copy, if ``stmts`` (four statements) is one."""
    group = tuple(x for x in stmts[:4] if isinstance(x, ir.Assign))
    if len(group) < 4:
        return None
    a0, v0 = group[0], group[0].value
    if not isinstance(v0, ir.Load | ir.LoadIdx) or "." not in a0.key or "." not in v0.key:
        return None
    dbase, sbase = a0.key.split(".")[0], v0.key.split(".")[0]
    written = {f"{dbase}.{f}" for f in PACKET_FIELDS}
    for idx in (a0.index, getattr(v0, "index", None)):  # evaluated once: must be unchanged
        if idx is not None and not (isinstance(idx, ir.Const)
                                    or isinstance(idx, ir.Load) and idx.key not in written):
            return None
    srcs: list[ir.Load | ir.LoadIdx] = []
    for a, f in zip(group, PACKET_FIELDS, strict=True):
        v = a.value
        if (a.key != f"{dbase}.{f}" or a.index != a0.index or a.line != a0.line
                or not isinstance(v, ir.Load | ir.LoadIdx) or type(v) is not type(v0)
                or v.key != f"{sbase}.{f}"
                or getattr(v, "index", None) != getattr(v0, "index", None)):
            return None
        srcs.append(v)
    return _PacketCopy(group, tuple(srcs))


@dataclass(frozen=True)
class _BTransition:
    target: int
    event: str | None
    cond: BFn | None
    cond_action: BStmt | None
    action: BStmt | None


@dataclass(frozen=True)
class _BState:
    name: str
    index: int
    count: int
    entry: BStmt | None
    during: BStmt | None
    exit: BStmt | None
    on: tuple[tuple[BFn, BStmt], ...]
    transitions: tuple[_BTransition, ...]


class CompiledBatchChart:
    """A chart model compiled for the batch engine; shared by any number of :class:`BatchChart`."""

    def __init__(self, model: ChartModel):
        self.model = model
        self.layout = lay = lane_layout(model)
        self.kinds, self.slots, self.size = lay.kinds, lay.slots, lay.size
        holders: dict[str, list[Any]] = {f.name: [None] for f in model.functions}
        funcs = {f.name: ([self.slots[f"{f.name}::{a}"] for a in f.inputs],
                          self.slots[f"{f.name}::{f.outputs[0]}"] if f.outputs else None,
                          holders[f.name]) for f in model.functions}
        comp = BatchCompiler(self.slots, lay.counts, funcs, lay.data_arrays, lay.local_arrays)
        comp.func_defs = {f.name: f for f in model.functions}
        for f in model.functions:
            holders[f.name][0] = labelled(comp.block(f.body.stmts), f.body.label, f.body.line)
        self.default_action = self._block(comp, model.default.action)
        names = [st.name for st in model.states]
        self.default_target = names.index(model.default.target)
        states = []
        for si, st in enumerate(model.states):
            trs = []
            for tr in st.transitions:
                cond = None
                if tr.condition is not None:
                    comp.line = tr.line
                    cond = labelled(truth_fn(comp.expr(tr.condition), tr.condition.type.kind),
                                    f"{tr.label}: condition", tr.line)
                trs.append(_BTransition(names.index(tr.target), tr.event, cond,
                                        self._block(comp, tr.condition_action),
                                        self._block(comp, tr.action)))
            on: list[tuple[BFn, BStmt]] = []
            for o in st.on:
                comp.line = o.line
                on.append((labelled(comp.expr(o.when), f"{o.body.label}.when", o.line),
                           labelled(comp.block(o.body.stmts), o.body.label, o.body.line)))
            states.append(_BState(st.name, si, lay.counts[st.name], self._block(comp, st.entry),
                                  self._block(comp, st.during), self._block(comp, st.exit),
                                  tuple(on), tuple(trs)))
        self.states = tuple(states)
        self.fors = tuple(comp.fors)
        self.params = {d.name: d for d in model.parameters}
        self.inputs = {d.name: d for d in model.inputs}
        self.outputs = {d.name: d for d in model.outputs}

    @staticmethod
    def _block(comp: BatchCompiler, block: ir.Block | None) -> BStmt | None:
        if block is None:
            return None
        return labelled(comp.block(block.stmts), block.label, block.line)

    def lane_params(self, overrides: Mapping[str, Any] | None, lanes: int) -> dict[str, Any]:
        """Per-lane parameter arrays (L,); a scalar value is the same in every lane."""
        return lane_params(self.model, overrides, lanes)


class BatchChart:
    """One chart running in L lanes, each with its own parameters, seed and state.

    ``seeds``: one seed per lane, or one int for every lane. Lane ``i`` reproduces
    ``ChartInstance(chart, params_i, seed=seeds[i], name=name, offset=offset_i)``.
    """

    def __init__(self, chart: ChartModel | CompiledChart | CompiledBatchChart, lanes: int,
                 params: Mapping[str, Any] | None = None, seeds: Sequence[int] | int = 0,
                 name: str | None = None, offset: float | Sequence[float] = 0.0,
                 compact_lanes: int | None = 512):
        if isinstance(chart, CompiledBatchChart):
            self.compiled = chart
        elif isinstance(chart, CompiledChart):  # compiled once per interpreted compilation
            cached = _COMPILED.get(chart)
            if cached is None:
                cached = _COMPILED[chart] = CompiledBatchChart(chart.model)
            self.compiled = cached
        else:
            self.compiled = CompiledBatchChart(chart)
        c = self.compiled
        if int(lanes) < 1:
            raise ParameterError(f"a batch needs at least one lane, not {lanes}")
        self.lanes = L = int(lanes)
        # a loop still running in at most a quarter of the lanes of a batch this large finishes
        # on a compacted copy of just those lanes (None: never)
        self.compact_lanes = int(compact_lanes) if compact_lanes is not None else 1 << 62
        self.name = name or c.model.name
        seed_list = [int(seeds)] * L if isinstance(seeds, int | np.integer) else \
            [int(s) for s in seeds]
        if len(seed_list) != L:
            raise ParameterError(f"give one seed or {L} seeds (one per lane), "
                                 f"not {len(seed_list)}")
        self.seeds = tuple(seed_list)
        self.params = c.lane_params(params, L)
        self._keys = np.array([stream_key(s, self.name) for s in seed_list], dtype=np.uint64)
        self._offset = np.broadcast_to(np.asarray(offset, np.float64), (L,)).copy()
        self._all = np.ones(L, bool)
        self._all.flags.writeable = False
        self._names = np.array([st.name for st in c.states], dtype=object)
        self._writers = {n: self._writer(d) for n, d in c.inputs.items()}
        self.reset()

    # ----------------------------------------------------------------- storage
    def reset(self) -> None:
        """Back to before the first tick (data re-initialised, same seeds and parameters)."""
        c, L = self.compiled, self.lanes
        self.S = initial_storage(c.layout, c.model, LaneSetup(L, self.params, self._keys,
                                                              self._offset, self._all,
                                                              self.compact_lanes))
        self._active = np.full(L, -1, np.int64)
        self._started = False
        self._check_loops()

    def _check_loops(self) -> None:
        """Reject loops whose bounds differ between lanes now rather than mid-run."""
        for loop_id, line, *fns in self.compiled.fors:
            try:
                with np.errstate(all="ignore"):
                    vals = [f(self.S, self._all) for f in fns]
            except (ChartRuntimeError, ArithmeticError, ValueError, TypeError):
                continue  # fails at run time, with the interpreted engine's message
            bounds = [uniform_int(v, self.compiled.model.file, line) for v in vals]
            if bounds[2] != 0:
                self.S[self.compiled.slots.forc][loop_id] = range(*bounds)

    def _writer(self, d: DataDecl) -> Callable[[Any], None]:
        keys = d.keys()
        idx = [(self.compiled.slots[k], NP[d.kind_of(k)], k) for k in keys]

        def write(v: Any) -> None:
            fields = v if d.dtype == "packet" else (v,)
            if len(fields) != len(idx):
                raise ParameterError(f"input '{d.name}' is a packet: give (value, stamp, seq, "
                                     "valid)")
            for (i, dt, k), x in zip(idx, fields, strict=True):
                if d.is_array:
                    self.S[i][...] = x  # (L, n) or one (n,) row for every lane
                else:
                    self.S[i] = lane_array(x, dt, self.lanes, k)
        return write

    def _read(self, d: DataDecl, copy: bool = True) -> Any:
        return read_datum(self.S, self.compiled.slots, d, self.lanes, copy)

    # --------------------------------------------------------------------- API
    @property
    def tick_count(self) -> int:
        return int(self.S[self.compiled.slots.tick])

    @property
    def active(self) -> np.ndarray:
        """Index of each lane's active state (into ``compiled.states``); -1 before the start."""
        return self._active.copy()

    def state_names(self) -> list[str | None]:
        if not self._started:
            return [None] * self.lanes
        return list(self._names[self._active])

    def set_inputs(self, inputs: Mapping[str, Any]) -> None:
        """Scalars: (L,) arrays or one value; packets: 4 fields of shape (L,) or (L, n)."""
        for name, v in inputs.items():
            w = self._writers.get(name)
            if w is None:
                raise ParameterError(f"chart '{self.compiled.model.name}' has no input '{name}'"
                                     + did_you_mean(name, list(self._writers)))
            w(v)

    def outputs(self) -> dict[str, Any]:
        """Copies of every output, with the lane dimension first."""
        return {n: self._read(d) for n, d in self.compiled.outputs.items()}

    def get(self, name: str, copy: bool = True) -> Any:
        """Any datum's current value in every lane (outputs, locals, parameters).

        ``copy=False`` returns the engine's own arrays (read-only use, valid until the next
        tick): the fast path for a scheduler copying outputs into its signals."""
        return self._read(self.compiled.model.datum(name), copy)

    def step(self, inputs: Mapping[str, Any] | None = None,
             events: Mapping[str, Any] | Iterable[str] | None = None) -> dict[str, Any]:
        """One tick; returns the outputs."""
        if inputs:
            self.set_inputs(inputs)
        self.tick(events)
        return self.outputs()

    def tick(self, events: Mapping[str, Any] | Iterable[str] | None = None) -> None:
        """One tick on inputs already written. ``events``: names present in every lane, or
        name -> bool per lane."""
        ev = lane_events(self.compiled.model, events, self.lanes) if events else {}
        with np.errstate(all="ignore"):  # lanes masked off may compute garbage; never raise
            self._tick(ev)
        self.S[self.compiled.slots.tick] += 1

    def _enter(self, st: _BState, m: np.ndarray) -> None:
        S = self.S
        S[st.count] = np.zeros(self.lanes, np.int64) if m is self._all else \
            np.where(m, 0, S[st.count])
        if st.entry is not None:
            st.entry(S, m)

    def _tick(self, events: dict[str, np.ndarray]) -> None:
        S, L, full, states = self.S, self.lanes, self._all, self.compiled.states
        if not self._started:
            if self.compiled.default_action is not None:
                self.compiled.default_action(S, full)
            self._enter(states[self.compiled.default_target], full)
            self._active = np.full(L, self.compiled.default_target, np.int64)
            self._started = True
            return
        active = self._active
        new_active = active
        for st in states:
            if len(states) == 1:
                ms, n = full, L
            else:
                ms = active == st.index
                n = int(np.count_nonzero(ms))
                if n == 0:
                    continue
                if n == L:
                    ms = full
            S[st.count] = S[st.count] + ms
            pending, npend = ms, n
            for tr in st.transitions:
                cand = pending
                if tr.event is not None:
                    present = events.get(tr.event)
                    if present is None:
                        continue
                    cand = cand & present
                if tr.cond is not None:
                    cand = cand & tr.cond(S, cand)
                nf = int(np.count_nonzero(cand))
                if nf == 0:
                    continue
                if nf == L:
                    cand = full
                for block in (tr.cond_action, st.exit, tr.action):
                    if block is not None:
                        block(S, cand)
                self._enter(states[tr.target], cand)
                new_active = np.where(cand, tr.target, new_active)
                pending, npend = pending & ~cand, npend - nf
                if npend == 0:
                    break
            if npend == 0:
                continue
            if npend == L:
                pending = full
            if st.during is not None:
                st.during(S, pending)
            for test, body in st.on:
                hit = pending & test(S, pending)
                nh = int(np.count_nonzero(hit))
                if nh:
                    body(S, full if nh == L else hit)
        self._active = new_active
