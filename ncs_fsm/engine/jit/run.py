"""Run a built diagram with the compiled engine: generate, load (cached), run the lanes, and
hand the results back in the scheduler's :class:`~ncs_fsm.diagram.schedule.RawRun`.

A chart's run-time error inside compiled code (:class:`~.runtime.LaneFault`) re-runs the same
lanes with the batch engine, which stops with the error every engine reports (same message,
tick and lane): the compiled code only detects that an error happens, the batch engine says
which. ``threads`` > 1 (``$NCS_FSM_THREADS``) splits the lanes into that many blocks, run by
as many Python threads at once on the one compiled lane function (it releases the GIL).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ...blocks.base import RunContext
from ...blocks.chartblock import ChartBlock
from ...blocks.probe import LinkProbe
from .blocks import declare_outputs, emit_block
from .cache import is_ready, load_module, mark_ready
from .chart_module import inline_into_callers
from .codegen import JitUnsupported
from .kernel import KernelSource, check_blocks

if TYPE_CHECKING:
    from ...diagram.build import Diagram
    from ...diagram.schedule import RawRun

HEADER = """import numpy as np
from numba import njit

from ncs_fsm.engine.jit.blocks_rt import abs_moments
from ncs_fsm.engine.jit.runtime import *  # noqa: F403
"""

__all__ = ["STATS", "compile_diagram", "run_compiled", "threads_default"]


@dataclass
class Stats:
    """Seconds spent loading/compiling generated code in this process (for reports)."""

    compile_s: float = 0.0
    runs: int = 0
    last: str = ""  # the engine that ran the last run: "compiled", or "batch" (a fallback)
    plain_calls: int = 0  # chart modules whose tick could not be marked for inlining


STATS = Stats()


def threads_default() -> int:
    """Threads of the compiled engine's lanes: ``$NCS_FSM_THREADS``, else 1."""
    try:
        return max(1, int(os.environ.get("NCS_FSM_THREADS", "1")))
    except ValueError:
        return 1


def _source(diagram: Diagram, ctx: RunContext, probes: bool, full: tuple[str, ...]
            ) -> tuple[str, KernelSource, list[Callable[[], None]], dict[str, np.ndarray]]:
    """:func:`_emit` for one thread, and the module text (the same for any number of threads:
    they change only the rows of the per-thread accumulators)."""
    ks, finish, logs = _emit(diagram, ctx, probes, full, 1)
    return _text(ks), ks, finish, logs


def _text(ks: KernelSource) -> str:
    """The lane function's module text of an emitted ``ks``."""
    inline = "\n\n".join(c for c in ks.chart_funcs if c)
    return HEADER + ks.imports() + "\n\n" + ks.source(inline)


def _emit(diagram: Diagram, ctx: RunContext, probes: bool, full: tuple[str, ...],
          threads: int) -> tuple[KernelSource, list[Callable[[], None]], dict[str, np.ndarray]]:
    """The lane function's source lines and its arrays, filled for the run of ``ctx``."""
    blocks = [b for b in diagram.blocks if probes or not isinstance(b, LinkProbe)]
    check_blocks(blocks)
    ks = KernelSource(blocks, ctx.lanes, threads)
    for b in blocks:
        declare_outputs(ks, b)
    finish = [f for f in (emit_block(ks, b, ctx) for b in blocks) if f is not None]
    logs: dict[str, np.ndarray] = {}
    for name, sid, kind in diagram.log:
        rows = ctx.lanes if name in full else ctx.keep
        logs[name] = arr = np.zeros((rows, ctx.ticks))
        v = ks.get(sid)
        val = v if kind == "value" else v[0]
        a = ks.arg(arr)
        ks.out.append(f"if ln < {a}.shape[0]:")
        ks.out.append(f"    {a}[ln, k] = {val}")
    return ks, finish, logs


def _load(text: str, ks: KernelSource) -> ModuleType:
    """Import the lane function's module ``text``, after the chart modules it imports."""
    for m in ks.charts.values():
        if not inline_into_callers(m):
            STATS.plain_calls += 1
    return load_module(text)


def compile_diagram(diagram: Diagram, probes: bool = True, full: tuple[str, ...] = (),
                    keep: int = 1) -> float:
    """Generate and compile (or load from the cache) the code of ``diagram`` without running
    it; returns the seconds it took. Raises :class:`~.codegen.JitUnsupported` naming what it
    cannot compile."""
    ctx = RunContext(diagram.base_step, 1, (0,), diagram.ticks, keep)
    text, ks, _, _ = _source(diagram, ctx, probes, full)
    t0 = time.perf_counter()
    _load(text, ks).run_lanes(0, 0, diagram.ticks, *ks.args())
    mark_ready(text)
    return time.perf_counter() - t0


def run_compiled(diagram: Diagram, seeds: Sequence[int], keep: int = 1,
                 full: tuple[str, ...] = (), progress: Callable[[int, int], None] | None = None,
                 probes: bool = True, threads: int | None = None) -> RawRun:
    """The compiled engine's :func:`~ncs_fsm.diagram.schedule.run`."""
    from ...diagram.schedule import RawRun
    from . import available

    if diagram.engine == "auto" and not available():
        return _rerun_batch(diagram, seeds, keep, full, progress, probes)
    from .runtime import LaneFault  # imports numba
    lanes = len(seeds)
    keep = max(0, min(keep, lanes))
    ctx = RunContext(diagram.base_step, lanes, tuple(int(s) for s in seeds), diagram.ticks, keep)
    n_threads = max(1, min(lanes, threads_default() if threads is None else int(threads)))
    try:
        ks, finish, logs = _emit(diagram, ctx, probes, full, n_threads)
    except JitUnsupported:
        if diagram.engine != "auto":
            raise
        return _rerun_batch(diagram, seeds, keep, full, progress, probes)
    ticks = diagram.ticks
    text = _text(ks)
    mod = _PREPARED.get(text)
    if mod is None and diagram.engine == "auto" and not is_ready(text):  # would not pay off
        return _rerun_batch(diagram, seeds, keep, full, progress, probes)
    args = ks.args()
    if mod is None:
        t0 = time.perf_counter()
        mod = _load(text, ks)
        mod.run_lanes(0, 0, ticks, *args)  # compiles, or loads the cached machine code
        STATS.compile_s += time.perf_counter() - t0
        _PREPARED[text] = mod
        while len(_PREPARED) > PREPARED_SIZE:
            _PREPARED.pop(next(iter(_PREPARED)))
    step = max(1, lanes // 20) if progress is not None else lanes
    try:
        for lo in range(0, lanes, step):
            hi = min(lanes, lo + step)
            _lanes(mod.run_lanes, lo, hi, ticks, ks, args, n_threads)
            if progress is not None:
                progress(ticks * hi // lanes, ticks)
    except LaneFault:
        return _rerun_batch(diagram, seeds, keep, full, progress, probes)
    ks.unpack(args)
    mark_ready(text)
    STATS.last = "compiled"
    STATS.runs += 1
    for f in finish:
        f()
    t = np.arange(ticks) * diagram.base_step
    cost = diagram.cost.result() if diagram.cost is not None else None
    probe_blocks = diagram.probes if probes else {}
    traces = {name: p.trace(ticks) for name, p in probe_blocks.items()}
    counts = {name: p.counts() for name, p in probe_blocks.items()}
    overflow: dict[str, np.ndarray] = {}
    for b in ks.blocks:
        lost = _lost(b, ks)
        if lost is not None:
            overflow[b.name] = np.asarray(lost, dtype=np.int64).copy()
    return RawRun(t, logs, cost, traces, counts, lanes, ctx.seeds, overflow)


# The loaded (and once called) module of the last lane function texts: a run whose generated
# text is one of them (tune's generations, a worker's sweep chunks, another diagram of the same
# structure) skips the loading; its arrays are its own, filled for its seeds and parameters. Keyed
# by the text itself, so a run is never served the code of another source.
_PREPARED: dict[str, ModuleType] = {}
PREPARED_SIZE = 16


def _lanes(kernel: Callable[..., int], lo: int, hi: int, ticks: int, ks: KernelSource,
           args: list[np.ndarray], threads: int) -> None:
    """Lanes ``lo..hi`` in ``threads`` blocks run by as many threads at once (the compiled
    code releases the GIL; each lane writes only its own rows, and thread ``i`` only row ``i``
    of the per-thread accumulators, so no order is needed)."""
    n = max(1, min(threads, hi - lo))
    if n == 1:
        kernel(lo, hi, ticks, *args)
        return
    from concurrent.futures import ThreadPoolExecutor

    size = -(-(hi - lo) // n)
    with ThreadPoolExecutor(n) as pool:
        jobs = [pool.submit(kernel, a, min(hi, a + size), ticks, *ks.thread_args(args, i))
                for i, a in enumerate(range(lo, hi, size))]
        for job in jobs:
            job.result()  # raises a lane's LaneFault


def _lost(b: Any, ks: KernelSource) -> np.ndarray | None:
    if isinstance(b, ChartBlock):
        if b.lost_port is None:
            return None
        return ks.stores[ks.get(b.out_ids[b.outputs.index(b.lost_port)])]
    lost: np.ndarray | None = getattr(b, "overflow", None) if b.type_name == "collect" else None
    return lost


def _rerun_batch(diagram: Diagram, seeds: Sequence[int], keep: int, full: tuple[str, ...],
                 progress: Callable[[int, int], None] | None, probes: bool) -> RawRun:
    """The same lanes on the batch engine, which raises the chart's error as every engine
    words it (or, should the batch engine run through, its result)."""
    from ...diagram.schedule import Runner

    STATS.last = "batch"
    charts = [b for b in diagram.blocks if isinstance(b, ChartBlock)]
    saved = [b.engine for b in charts]
    for b in charts:
        b.engine = "batch"
    try:
        runner = Runner(diagram, seeds, keep, full, probes)
        for k in range(runner.ticks):
            runner.step()
            if progress is not None:
                progress(k + 1, runner.ticks)
        return runner.finish()
    finally:
        for b, e in zip(charts, saved, strict=True):
            b.engine = e
