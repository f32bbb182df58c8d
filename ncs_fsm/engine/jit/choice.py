"""The default engine of a many-run job (``engine="auto"``): decided once, at the top of the job
(:func:`ncs_fsm.simulate`, :func:`ncs_fsm.tune.ga.tune`, :func:`ncs_fsm.sweep.sweep`), by the
work to do, the compile included.

- numba not installed, or a diagram the compiled engine cannot run: the batch engine;
- the diagram's compiled code in the cache: the compiled engine (loading it costs about a
  second);
- else the compiled engine when the estimated time of the whole job on the batch engine is
  more than :data:`MARGIN` times the estimated compile time, the batch engine otherwise.

The estimates are constants measured on the development machine (docs/engine-semantics.md,
"Engines", compile time): the batch engine's speed in lane-ticks per second
(:data:`BATCH_LANE_TICKS_PER_S`), and the compile time of a diagram from its number of chart
blocks (:func:`compile_estimate`). They are rough; ``MARGIN`` keeps a wrong guess cheap, and
``engine="batch"`` or ``"compiled"`` forces either.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ...diagram.build import Diagram

# Batch engine, paper loop, 384 lanes per call (tune's generation: 24 candidates x 16 seeds):
# lane-ticks per second of CPU time, median of 3 rounds 237k-309k (about 520k at 1000 lanes;
# docs/engine-semantics.md says how it was measured)
BATCH_LANE_TICKS_PER_S = 300_000.0
# Cold compile (empty cache) of the paper loop, 6 chart blocks: about 20 s of CPU, of which
# about 6 s go to the helpers every diagram calls; the rest split over the chart blocks.
COMPILE_BASE_S = 6.0
COMPILE_S_PER_CHART_BLOCK = 2.5
MARGIN = 2.0  # compile only when the batch job is estimated to take longer than twice that

__all__ = ["BATCH_LANE_TICKS_PER_S", "COMPILE_BASE_S", "COMPILE_S_PER_CHART_BLOCK", "MARGIN",
           "EngineChoice", "choose", "choose_for", "compile_estimate", "workers_of"]


@dataclass(frozen=True)
class EngineChoice:
    """The engine a job runs on (``"compiled"`` or ``"batch"``) and why, in a few words."""

    engine: str
    reason: str


def compile_estimate(chart_blocks: int) -> float:
    """Estimated seconds of a cold compile of a diagram with ``chart_blocks`` chart blocks."""
    return COMPILE_BASE_S + COMPILE_S_PER_CHART_BLOCK * chart_blocks


def choose(cached: bool, lane_ticks: int, chart_blocks: int, workers: int = 1) -> EngineChoice:
    """The decision on the figures alone: whether the code is ``cached``, the job's
    ``lane_ticks`` (realisations x ticks, summed over the job), the diagram's chart blocks and
    the worker processes sharing the job (each of them compiles, or loads, the code)."""
    if cached:
        return EngineChoice("compiled", "auto: its code is cached")
    workers = max(1, workers)
    batch_s = lane_ticks / BATCH_LANE_TICKS_PER_S / workers
    compile_s = compile_estimate(chart_blocks)
    per = f" per worker ({workers})" if workers > 1 else ""
    figures = f"batch ~{batch_s:.3g} s{per}, compile ~{compile_s:.2g} s"
    if batch_s > MARGIN * compile_s:
        return EngineChoice("compiled", f"auto: {figures}, worth compiling")
    return EngineChoice("batch", f"auto: {figures}, not worth compiling")


def workers_of(workers: int = 1, dask_workers: int | None = None,
               executor: object = None) -> int:
    """The worker processes of a job's backend, as far as known before it starts (an
    executor's, ``dask_workers``, ``workers``; a remote Dask scheduler's are not known: 1)."""
    n = getattr(executor, "workers", None) if executor is not None else dask_workers
    return max(1, int(n if isinstance(n, int) else workers))


def choose_for(d: Diagram, lane_ticks: int, probes: bool = True,
               full: tuple[str, ...] = (), workers: int = 1) -> EngineChoice:
    """The decision for diagram ``d`` (built with any engine) running ``lane_ticks`` in all,
    each run with the link probes (``probes``) and logging ``full`` for every lane, as the job
    will (the code looked up in the cache is the code of such a run), on ``workers``
    processes."""
    from . import available

    if not available():
        return EngineChoice("batch", "auto: numba is not installed")
    from ...blocks.base import RunContext
    from ...blocks.chartblock import ChartBlock
    from .cache import is_ready
    from .codegen import JitUnsupported
    from .run import _source

    ctx = RunContext(d.base_step, 1, (0,), d.ticks, 1)
    try:
        text = _source(d, ctx, probes, full)[0]
    except JitUnsupported as exc:
        return EngineChoice("batch", f"auto: the compiled engine cannot run it ({exc})")
    charts = sum(isinstance(b, ChartBlock) for b in d.blocks)
    return choose(is_ready(text), lane_ticks, charts, workers)
