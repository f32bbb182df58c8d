"""The jobs of :func:`ncs_fsm.simulate` (and of a sweep's chunks,
:func:`ncs_fsm.sweep.run.run_chunk`): consecutive realisations simulated by one worker.

A :class:`SimPart` names its realisations (their seeds and the number of the first) and what
the diagram is built from (:class:`DiagramBuild`); :func:`run_part` simulates them ``chunk`` at
a time and returns what the caller puts together (:class:`PartResult`): the per-run figures, the
packet counts, the kept runs, and the envelope of the logged signals as statistics of fixed
*blocks* of runs.

Bit for bit whatever the cut: a realisation's figures do not depend on the runs simulated with
it, and the envelope (mean and standard deviation over runs, per tick) is the merge, in run
order, of blocks of ``block`` consecutive runs counted from run 0 (:func:`envelope_block`, a
function of the runs, the ticks and the signals only). Parts start on a block boundary and a
part's chunks carry an unfinished block over to the next one, so neither ``chunk`` nor the
workers change a block, and merging the blocks in order gives the same bits.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .analysis.execution import Executor, content_digest, open_executor, worker_memo
from .analysis.metrics import step_metrics
from .analysis.montecarlo import block_stats, diverged_runs
from .blocks.probe import LinkCounts, PacketTrace
from .diagram.build import Diagram, build
from .diagram.file import DiagramSpec
from .diagram.schedule import run
from .diagram.values import chart_sources

PER_RUN = ("J", "IAE", "ISE", "ITAE", "ISCO", "overshoot_pct", "rise_time", "settling_time")
MAX_BLOCK = 256  # runs of one envelope block
BLOCK_VALUES = 2_500_000  # logged values one unfinished block may hold

Block = tuple[int, np.ndarray, np.ndarray]  # runs that did not diverge, mean, m2

__all__ = ["DiagramBuild", "PartResult", "SimOptions", "SimPart", "envelope_block", "run_part",
           "run_parts"]


@dataclass(frozen=True)
class DiagramBuild:
    """What a job's diagram is built from: the spec, its overrides, the build's options and the
    charts' texts (path, text), read by the caller so that a worker needs no chart file."""

    spec: DiagramSpec
    overrides: tuple[tuple[str, Any], ...]
    network: bool
    engine: str
    base_step: float | None = None
    horizon: float | None = None
    texts: tuple[tuple[str, str], ...] = ()

    def build(self) -> tuple[Diagram, dict[str, str]]:
        """The diagram, its charts from :attr:`texts` where given (else from the disk), and the
        texts of every chart it read (:func:`~ncs_fsm.diagram.values.chart_sources`)."""
        with chart_sources(dict(self.texts)) as seen:
            return build(self.spec, dict(self.overrides), network=self.network,
                         engine=self.engine, base_step=self.base_step,
                         horizon=self.horizon), seen

    def noted(self) -> tuple[Diagram, DiagramBuild]:
        """The diagram built here, and this with the texts of the charts it read (what the
        caller of a parallel run ships with its jobs)."""
        d, seen = self.build()
        return d, replace(self, texts=tuple(sorted(seen.items())))

    def diagram(self) -> Diagram:
        """The diagram, built once per worker process and thread for the same contents
        (:func:`~ncs_fsm.analysis.execution.worker_memo`): the jobs of one diagram that a
        worker runs one after the other (parts of a simulation, chunks of a sweep point, lanes
        of a tuning run) share one build."""
        return worker_memo(content_digest("build", self), lambda: self.build()[0])


def envelope_block(runs: int, ticks: int, signals: int) -> int:
    """Runs per envelope block: about a sixteenth of the runs, at most :data:`MAX_BLOCK`, and
    small enough that an unfinished block holds at most :data:`BLOCK_VALUES` values."""
    room = BLOCK_VALUES // max(1, signals * ticks)
    return max(1, min(MAX_BLOCK, -(-runs // 16), room))


@dataclass(frozen=True)
class SimOptions:
    """How simulate() runs the realisations (the same for all parts)."""

    divergence_bound: float
    full: tuple[str, ...]
    keep: int  # runs 0 .. keep-1 are kept whole
    chunk: int


@dataclass(frozen=True)
class SimPart:
    """Realisations ``seeds`` (run ``first`` onwards) of one diagram, as simulate() builds it."""

    target: DiagramBuild
    divergence_bound: float
    full: tuple[str, ...]  # signals logged for every run (the envelopes)
    seeds: tuple[int, ...]
    first: int  # the number of the first run in the caller's runs (a label: not simulated on)
    keep: int  # the first ``keep`` runs of this part are kept whole
    chunk: int  # runs simulated side by side at most
    block: int  # runs per envelope block (parts start on a block boundary)
    envelopes: bool = True  # False: no envelope (blocks, bands) of the ``full`` signals


@dataclass(frozen=True, eq=False)
class PartResult:
    t: np.ndarray
    per_run: dict[str, np.ndarray]
    diverged: np.ndarray
    counts: dict[str, list[LinkCounts]]
    kept: list[dict[str, np.ndarray]]
    traces: list[dict[str, PacketTrace]]
    overflow: dict[str, int]
    blocks: dict[str, list[Block]]  # per envelope signal, the part's blocks in run order
    bands: dict[str, tuple[np.ndarray, np.ndarray]]  # per envelope signal, min and max
    engine: str  # what ran ("auto": compiled, or batch when its code was not cached)


class _Blocks:
    """Cuts consecutive runs into envelope blocks, holding an unfinished one."""

    def __init__(self, size: int, full: tuple[str, ...]):
        self.size = size
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in full}
        self.bad: list[np.ndarray] = []
        self.held = 0
        self.out: dict[str, list[Block]] = {k: [] for k in full}

    def add(self, logs: dict[str, np.ndarray], bad: np.ndarray) -> None:
        for k, rows in self.rows.items():
            rows.append(logs[k])
        self.bad.append(bad)
        self.held += bad.size
        while self.held >= self.size:
            self._emit(self.size)

    def finish(self) -> dict[str, list[Block]]:
        if self.held:
            self._emit(self.held)
        return self.out

    def _emit(self, n: int) -> None:
        bad = np.concatenate(self.bad)
        self.bad = [bad[n:]]
        for k, rows in self.rows.items():
            x = np.concatenate(rows, axis=0)
            self.rows[k] = [x[n:]]
            good = np.ascontiguousarray(x[:n][~bad[:n]])
            if good.shape[0]:
                self.out[k].append(block_stats(good))
        self.held -= n


def run_part(job: SimPart, d: Diagram | None = None,
             progress: Any = None) -> PartResult:
    """Simulate one part (on ``d`` when the caller has built it; a worker builds it once and
    keeps it, :meth:`DiagramBuild.diagram`). ``progress(done, total)``
    counts run-steps of this part."""
    if d is None:
        d = job.target.diagram()
    runs = len(job.seeds)
    per: dict[str, list[np.ndarray]] = {k: [] for k in PER_RUN}
    counts: dict[str, list[LinkCounts]] = {k: [] for k in d.probes}
    kept: list[dict[str, np.ndarray]] = []
    traces: list[dict[str, PacketTrace]] = []
    bad_parts: list[np.ndarray] = []
    overflow: dict[str, int] = {}
    env = job.full if job.envelopes else ()
    blocks = _Blocks(job.block, env)
    bands: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    t = np.zeros(0)
    ran = ""
    for lo in range(0, runs, job.chunk):
        part = list(job.seeds[lo:lo + job.chunk])
        n_keep = max(0, min(job.keep - lo, len(part)))

        def chunk_progress(k: int, ticks: int, offset: int = lo, n: int = len(part)) -> None:
            progress(offset * ticks + k * n, runs * ticks)

        with np.errstate(all="ignore"):  # a diverging run is reported, not warned about
            raw = run(d, part, keep=n_keep, full=job.full,
                      progress=chunk_progress if progress is not None else None)
            y = raw.logs.get("y")
            ms = [step_metrics(raw.t, y[i]) for i in range(len(part))] if y is not None else []
        if d.engine == "auto":
            from .engine.jit.run import STATS

            ran = STATS.last or "batch"
        t = raw.t
        if n_keep:
            kept.append({k: v[:n_keep] for k, v in raw.logs.items()})
            traces.append(raw.traces)
        for k in ("J", "IAE", "ISE", "ITAE", "ISCO"):  # NaN when the diagram has no cost block
            per[k].append(getattr(raw.cost, k) if raw.cost is not None else
                          np.full(len(part), math.nan))
        for k in ("overshoot_pct", "rise_time", "settling_time"):
            per[k].append(np.array([getattr(m, k) for m in ms]) if ms else
                          np.full(len(part), math.nan))
        bad = diverged_runs(raw.cost.J if raw.cost is not None else None, y,
                            job.divergence_bound) \
            if (raw.cost is not None or y is not None) else np.zeros(len(part), dtype=bool)
        bad_parts.append(bad)
        with np.errstate(all="ignore"):
            blocks.add({k: raw.logs[k] for k in env}, bad)
            for k in env:
                x = raw.logs[k][~bad]
                if x.shape[0]:
                    lo_hi = (x.min(axis=0), x.max(axis=0))
                    old = bands.get(k)
                    bands[k] = lo_hi if old is None else (np.minimum(old[0], lo_hi[0]),
                                                          np.maximum(old[1], lo_hi[1]))
        for name, cnt in raw.counts.items():
            counts[name].append(cnt)
        for name, lost in raw.overflow.items():
            overflow[name] = overflow.get(name, 0) + int(lost.sum())
    with np.errstate(all="ignore"):
        done_blocks = blocks.finish()
    return PartResult(t, {k: np.concatenate(v) for k, v in per.items() if v},
                      np.concatenate(bad_parts), counts, kept, traces, overflow, done_blocks,
                      bands, ran or d.engine)


JOBS_PER_WORKER = 8  # parts per worker at most (progress and balance; fewer when runs are few)


def run_parts(d: Diagram, target: DiagramBuild, seeds: list[int], opts: SimOptions,
              progress: Any, workers: int, scheduler: str | None, dask_workers: int | None,
              executor: Executor | None) -> list[PartResult]:
    """All runs, as parts in run order: one part in this process (on ``d``, with
    ``progress`` per step), or parts of whole envelope blocks on the executor (``progress``
    as parts finish)."""
    runs = len(seeds)
    block = envelope_block(runs, d.ticks, len(opts.full))
    with contextlib.ExitStack() as stack:
        ex = executor
        if ex is None and (workers, scheduler, dask_workers) != (1, None, None):
            ex = stack.enter_context(open_executor(workers, scheduler, dask_workers))
        n = 1 if ex is None or ex.runs_here(2) else \
            max(ex.workers, min(-(-runs // opts.chunk), JOBS_PER_WORKER * ex.workers))
        per_part = -(-runs // n)
        size = -(-per_part // block) * block  # runs per part: whole blocks
        jobs = [SimPart(target, opts.divergence_bound, opts.full, tuple(seeds[lo:lo + size]),
                        lo, max(0, min(opts.keep - lo, size)), opts.chunk, block)
                for lo in range(0, runs, size)]
        if ex is None or ex.runs_here(len(jobs)):  # one part: here, on ``d``, with progress
            return [run_part(jobs[0], d, progress)]
        out: dict[int, PartResult] = {}
        ticks = d.ticks

        def done(i: int, res: PartResult) -> None:
            out[i] = res
            if progress is not None:
                progress(sum(len(jobs[k].seeds) for k in out) * ticks, runs * ticks)

        ex.run(run_part, jobs, done)
        return [out[i] for i in range(len(jobs))]
