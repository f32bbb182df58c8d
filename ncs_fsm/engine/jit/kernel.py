"""A built diagram as the source of one compiled function per lane: every tick, every block in
schedule order, every chart tick (the charts' functions come from :mod:`.codegen`).

``run_lanes(lo, hi, T, pd, ..., a0, a1, ...)`` runs lanes ``lo..hi`` for ``T`` ticks on the
arrays it is given (block state, chart storage, logs, probe tables; the per-lane ones packed
into one table per element type and rank, :meth:`KernelSource.lane`), each lane in the order of
:class:`~ncs_fsm.diagram.schedule.Runner`: at tick k the blocks due compute their outputs in
execution order, the logger records, then the blocks due update. Value and packet signals are
local variables of the lane, frames and dense signals rows of the packed tables. Parallel lanes
are blocks of lanes run by threads at once (:mod:`.run`; the compiled code releases the GIL), so
there is no second, parallel function to compile. Structure (block order, sample times, sizes of
the generated storage) is in the source; numbers (gains, plant matrices, chart parameters) are
in the arrays, so a new gain or parameter reuses the compiled code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...blocks.base import Block, SampleTime
from ...blocks.basic import Collect, Packetize, Step, Sum, Unpack, Wire
from ...blocks.chartblock import ChartBlock
from ...blocks.control import CostBlock, PIBlock, PlantBlock
from ...blocks.probe import LinkProbe
from .chart_module import ChartModule
from .codegen import JitUnsupported

__all__ = ["KernelSource"]


# the letter of the packed tables of each element type (:meth:`KernelSource.lane`): ``p<x>``
# holds the arrays of one value per lane, ``r<x>`` those of a row per lane
PACKED = {np.dtype(np.float64): "d", np.dtype(np.int64): "q", np.dtype(np.bool_): "b",
          np.dtype(np.uint64): "u"}


def _width(a: np.ndarray) -> int:
    return 1 if a.ndim == 1 else int(a.shape[1])


def _hit(s: SampleTime) -> str:
    if s.period is None:
        return ""
    if s.offset == 0:
        return "True" if s.period == 1 else f"k % {s.period} == 0"
    return f"k >= {s.offset} and (k - {s.offset}) % {s.period} == 0"


@dataclass
class KernelSource:
    """The generated source of a diagram and the arrays its lane function takes (filled in by
    :mod:`.run`, which owns the allocation); ``finish`` callbacks read the results back."""

    blocks: list[Block]
    lanes: int
    threads: int = 1  # rows of the per-thread accumulators
    arrays: list[np.ndarray] = field(default_factory=list)
    params: list[str] = field(default_factory=list)
    init: list[str] = field(default_factory=list)
    out: list[str] = field(default_factory=list)
    upd: list[str] = field(default_factory=list)
    end: list[str] = field(default_factory=list)
    charts: dict[str, ChartModule] = field(default_factory=dict)  # alias -> chart module
    chart_funcs: list[str] = field(default_factory=list)  # inline charts' helper functions
    per_thread: list[int] = field(default_factory=list)  # arrays of a row per thread, summed
    sig: dict[int, tuple[str, Any]] = field(default_factory=dict)  # sid -> (kind, names)
    stores: dict[str, np.ndarray] = field(default_factory=dict)  # value local -> its (L,) array
    hits: dict[int, str] = field(default_factory=dict)  # sid -> hit stamp (a message port)
    packs: dict[str, list[np.ndarray]] = field(default_factory=dict)  # table -> its columns
    n: int = 0

    def arg(self, a: np.ndarray) -> str:
        self.params.append(f"a{len(self.params)}")
        self.arrays.append(a)
        return self.params[-1]

    def lane(self, a: np.ndarray) -> str:
        """Lane ``ln``'s part of the per-lane array ``a``: its element (shape (lanes,)) or its
        row (shape (lanes, w)), as columns of the packed table of its type and rank,
        ``pd[ln, 3]`` or ``rd[ln, 8:12]`` (one argument per table instead of one per array;
        the columns are constants of the source, and ``a`` gets its columns back after the
        run, :meth:`unpack`)."""
        if a.dtype not in PACKED or a.ndim not in (1, 2):
            raise TypeError(f"no packed table holds {a.dtype} arrays of rank {a.ndim}")
        table = ("p" if a.ndim == 1 else "r") + PACKED[a.dtype]
        cols = self.packs.setdefault(table, [])
        at = sum(_width(c) for c in cols)
        cols.append(a)
        return f"{table}[ln, {at}]" if a.ndim == 1 else f"{table}[ln, {at}:{at + _width(a)}]"

    def args(self) -> list[np.ndarray]:
        """The arguments of ``run_lanes`` after ``lo, hi, T``: the packed tables (filled from
        their arrays' current values), then the other arrays."""
        tables = [np.ascontiguousarray(np.column_stack(cols)) for cols in self.packs.values()]
        return [*tables, *self.arrays]

    def thread_args(self, args: list[np.ndarray], i: int) -> list[np.ndarray]:
        """``args`` (of :meth:`args`) for thread ``i`` of a parallel run: its own row of each
        per-thread accumulator."""
        mine = list(args)
        for j in self.per_thread:  # indices of self.arrays, which follow the tables
            j += len(self.packs)
            mine[j] = mine[j][i:i + 1]
        return mine

    def unpack(self, args: list[np.ndarray]) -> None:
        """Copy the packed tables of ``args`` (of :meth:`args`, after the run) back into their
        arrays."""
        for table, cols in zip(args[:len(self.packs)], self.packs.values(), strict=True):
            at = 0
            for a in cols:
                w = _width(a)
                a[...] = table[:, at] if a.ndim == 1 else table[:, at:at + w]
                at += w

    def chart(self, mod: ChartModule) -> str:
        """The name the lane function calls chart module ``mod``'s tick by (one per module)."""
        for alias, m in self.charts.items():
            if m.name == mod.name:
                return alias
        alias = f"chart{len(self.charts)}"
        self.charts[alias] = mod
        return alias

    def imports(self) -> str:
        """The import lines of the chart modules the lane function calls (whose ticks LLVM
        inlines: :func:`.chart_module.inline_into_callers`; the comment keys the cache)."""
        lines = [f"from {m.name} import tick as {alias}" for alias, m in self.charts.items()]
        return "\n".join(["# chart ticks inlined by LLVM", *lines] if lines else [])

    def tmp(self, stem: str = "v") -> str:
        self.n += 1
        return f"{stem}{self.n}"

    # ---------------------------------------------------------------- signals
    def value(self, sid: int, initial: Any, dtype: Any = np.float64) -> str:
        """A value signal: a local, written back to an (L,) array at the end of the lane."""
        name = f"s{sid}"
        store = np.full(self.lanes, initial, dtype=dtype)
        a = self.lane(store)
        self.init.append(f"{name} = {a}")
        self.end.append(f"{a} = {name}")
        self.sig[sid] = ("value", name)
        self.stores[name] = store
        return name

    def packet(self, sid: int) -> tuple[str, str, str, str]:
        names = tuple(f"s{sid}_{i}" for i in range(4))
        for name, dt in zip(names, (np.float64, np.float64, np.int64, np.bool_), strict=True):
            a = self.lane(np.zeros(self.lanes, dtype=dt))
            self.init.append(f"{name} = {a}")
            self.end.append(f"{a} = {name}")
        self.sig[sid] = ("packet", names)
        return names[0], names[1], names[2], names[3]

    def frame(self, sid: int, fields: tuple[np.ndarray, ...]) -> tuple[str, ...]:
        names = tuple(f"s{sid}_{i}" for i in range(4))
        for name, arr in zip(names, fields, strict=True):
            self.init.append(f"{name} = {self.lane(arr)}")
        self.sig[sid] = ("frame", names)
        return names

    def dense(self, sid: int, width: int) -> str:
        name = f"s{sid}"
        self.init.append(f"{name} = {self.lane(np.zeros((self.lanes, width)))}")
        self.sig[sid] = ("dense", name)
        return name

    def get(self, sid: int) -> Any:
        if sid not in self.sig:
            raise JitUnsupported(f"signal {sid} is read before it is produced")
        return self.sig[sid][1]

    # ------------------------------------------------------------------ emit
    def due(self, b: Block, lines: list[str], into: list[str]) -> None:
        cond = _hit(b.sample)
        if not lines:
            return
        if cond in ("", "True"):
            into.extend(lines)
            return
        into.append(f"if {cond}:")
        into.extend("    " + x for x in lines)

    def source(self, chart_text: str) -> str:
        """The module text: the inline charts' helpers and ``run_lanes``."""
        params = ", ".join(["lo", "hi", "T", *self.packs, *self.params])
        body = ["        " + x for x in self.init]
        body.append("        for k in range(T):")
        body += ["            " + x for x in self.out + self.upd]
        body.append("            pass")
        body += ["        " + x for x in self.end]
        text = "\n".join(body)
        return (f"{chart_text}\n\n@njit(**JIT)\ndef run_lanes({params}):\n"
                f"    for ln in range(lo, hi):\n{text}\n    return 0\n")


Emitter = Callable[[KernelSource, Any], None]
SUPPORTED = (Step, Sum, Packetize, Unpack, Wire, Collect, ChartBlock, LinkProbe, PlantBlock,
             PIBlock, CostBlock)


def check_blocks(blocks: list[Block]) -> None:
    """Refuse, naming it, a block (or a chart's interface) the kernel cannot write."""
    for b in blocks:
        if type(b) not in SUPPORTED:
            raise JitUnsupported(f"the compiled engine does not support block '{b.name}' of "
                                 f"type {b.type_name}; use --engine batch")
