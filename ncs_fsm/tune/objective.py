"""The stochastic objective E[J](Kp, Ki), evaluated for a whole population at once.

Every candidate is simulated on the same M seeds (common random numbers: candidates are compared
on the same network luck). A population of P candidates is one scheduler run over P*M lanes, each
lane with its own gains and seed; lanes are independent, so splitting them among worker
processes or chunks changes nothing in the result. A diverging run (J infinite, NaN, or above
``PENALTY``, the divergence bound of :mod:`ncs_fsm.analysis.montecarlo`) scores ``PENALTY``: its
candidate is ranked last, never a crash, and counted as diverged.

:class:`Evaluator` is the one small interface the optimisers use; :class:`LaneEvaluator` runs
the lanes through the execution layer (:mod:`ncs_fsm.analysis.execution`: this process, local
worker processes or Dask), and another engine can be plugged in by implementing ``evaluate``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from ..analysis.execution import Executor, check_backend, open_executor
from ..analysis.montecarlo import DIVERGENCE_BOUND
from ..blocks.control import PIBlock
from ..diagram.build import Diagram
from ..diagram.file import DiagramSpec
from ..diagram.schedule import run
from ..errors import ParameterError
from ..simulate import decide_engine
from ..simulate_parts import DiagramBuild

PENALTY = DIVERGENCE_BOUND  # the score of a diverging run (1e6)
ProgressFn = Callable[[int, int], None]


class Evaluator(Protocol):
    """Maps gains of shape (P, 2) to per-candidate, per-seed costs of shape (P, M)."""

    seeds: tuple[int, ...]

    def evaluate(self, gains: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Scenario:
    """What is simulated: the diagram, its overrides, and how."""

    spec: DiagramSpec
    overrides: tuple[tuple[str, Any], ...] = ()
    engine: str = "auto"  # decided by tune() for the whole job (decided())
    network: bool = True
    horizon: float | None = None
    chunk: int = 4000
    texts: tuple[tuple[str, str], ...] = ()  # charts' texts shipped to workers (path, text)

    def build(self) -> Diagram:
        """The diagram, its charts from :attr:`texts` where given (else from the disk)."""
        return self.target().build()[0]

    def target(self) -> DiagramBuild:
        """What the diagram is built from."""
        return DiagramBuild(self.spec, self.overrides, self.network, self.engine,
                            horizon=self.horizon, texts=self.texts)


def pi_block(d: Diagram) -> PIBlock:
    pis = [b for b in d.blocks if isinstance(b, PIBlock)]
    if len(pis) != 1:
        raise ParameterError(f"tuning needs exactly one pi block in diagram '{d.spec.name}', "
                             f"found {len(pis)}")
    return pis[0]


def lane_costs(d: Diagram, gains: np.ndarray, seeds: Sequence[int], chunk: int,
               progress: ProgressFn | None = None) -> np.ndarray:
    """J of every (candidate, seed) pair, shape (P, M), on an already built diagram; diverging
    runs score ``PENALTY``. ``progress(done, total)`` counts lane-steps."""
    kp, ki, lane_seeds = _lanes(gains, seeds)
    return lane_J(d, kp, ki, lane_seeds, chunk, progress).reshape(gains.shape[0], len(seeds))


def _lanes(gains: np.ndarray, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kp, Ki and seed of every lane, candidate by candidate (P*M lanes)."""
    m = len(seeds)
    return (np.repeat(gains[:, 0], m), np.repeat(gains[:, 1], m),
            np.tile(np.asarray(seeds, dtype=np.int64), gains.shape[0]))


def lane_J(d: Diagram, kp: np.ndarray, ki: np.ndarray, seeds: np.ndarray, chunk: int,
           progress: ProgressFn | None = None) -> np.ndarray:
    """J of every lane (its own gains and seed), ``PENALTY`` for a diverging one. A lane's J does
    not depend on the other lanes run with it, so any cut of the lanes gives the same bits."""
    if d.cost is None:
        raise ParameterError(f"diagram '{d.spec.name}' has no cost block to minimise")
    pi = pi_block(d)
    n = seeds.size
    out = np.empty(n)
    saved = (pi.kp, pi.ki)
    try:
        for lo in range(0, n, chunk):
            hi = min(lo + chunk, n)
            pi.kp, pi.ki = kp[lo:hi], ki[lo:hi]

            def step(k: int, ticks: int, lo: int = lo, w: int = hi - lo) -> None:
                if progress is not None:
                    progress(lo * ticks + k * w, n * ticks)

            with np.errstate(all="ignore"):
                raw = run(d, [int(s) for s in seeds[lo:hi]], keep=0, probes=False,
                          progress=step if progress is not None else None)
            assert raw.cost is not None
            out[lo:hi] = raw.cost.J
    finally:
        pi.kp, pi.ki = saved
    bad = ~np.isfinite(out) | (out > PENALTY)  # the divergence test of analysis.montecarlo
    out[bad] = PENALTY
    return out


@dataclass(frozen=True, eq=False)
class LaneJob:
    """Lanes of one evaluation (the unit of work of the execution layer)."""

    scenario: Scenario
    kp: np.ndarray
    ki: np.ndarray
    seeds: np.ndarray


def run_lanes(job: LaneJob) -> np.ndarray:
    """J of a job's lanes; the worker builds the scenario's diagram once and keeps it."""
    d = job.scenario.target().diagram()
    return lane_J(d, job.kp, job.ki, job.seeds, job.scenario.chunk)


class LaneEvaluator:
    """Evaluates populations on the diagram through the execution layer
    (:mod:`ncs_fsm.analysis.execution`): in this process, on ``workers`` local processes, or
    on Dask (``scheduler="tcp://HOST:PORT"`` or a local cluster of ``dask_workers``), or on an
    ``executor`` the caller opened (and closes). The lanes of a call are cut into about one job
    per worker; the result does not depend on the cut.

    ``progress(done, total)``, if set, is called during each :meth:`evaluate` with the fraction
    of that call done (lane-steps in this process; jobs finished with workers); ``calls``
    counts the calls so far."""

    def __init__(self, scenario: Scenario, seeds: Sequence[int], workers: int = 1,
                 progress: ProgressFn | None = None, *, scheduler: str | None = None,
                 dask_workers: int | None = None, executor: Executor | None = None):
        check_backend(workers, scheduler, dask_workers, executor)
        self.scenario = scenario
        self.seeds = tuple(int(s) for s in seeds)
        self.evaluations = 0  # realisations simulated
        self.calls = 0
        self.progress = progress
        self._backend = (workers, scheduler, dask_workers)
        self._executor = executor
        self._own = executor is None and (workers, scheduler, dask_workers) != (1, None, None)
        self._diagram: Diagram | None = None

    @property
    def executor(self) -> Executor | None:
        """The executor of the parallel calls (opened at the first one), None in-process."""
        if self._executor is None and self._own:
            self._executor = open_executor(*self._backend)
        return self._executor

    def evaluate(self, gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(np.asarray(gains, dtype=np.float64))
        p, m = gains.shape[0], len(self.seeds)
        self.evaluations += p * m
        self.calls += 1
        kp, ki, seeds = _lanes(gains, self.seeds)
        ex = self.executor
        if self._diagram is None:  # built here once: the texts it read travel with the jobs
            self._diagram, target = self.scenario.target().noted()
            self.scenario = replace(self.scenario, texts=target.texts)
        if ex is None or ex.runs_here(min(p * m, ex.workers)):
            return lane_J(self._diagram, kp, ki, seeds, self.scenario.chunk,
                          self.progress).reshape(p, m)
        size = min(self.scenario.chunk, -(-p * m // ex.workers))
        cuts = range(0, p * m, size)
        jobs = [LaneJob(self.scenario, kp[lo:lo + size], ki[lo:lo + size], seeds[lo:lo + size])
                for lo in cuts]
        out = np.empty(p * m)
        finished = [0]

        def done(i: int, j: np.ndarray) -> None:
            out[i * size:i * size + j.size] = j
            finished[0] += 1
            if self.progress is not None:
                self.progress(finished[0], len(jobs))

        ex.run(run_lanes, jobs, done)
        return out.reshape(p, m)

    def close(self) -> None:
        if self._own and self._executor is not None:
            self._executor.close()
            self._executor = None

    def __enter__(self) -> LaneEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def decided(scenario: Scenario, realisations: int, workers: int = 1,
            d: Diagram | None = None) -> tuple[Scenario, str]:
    """The scenario on the engine of a tuning job of ``realisations`` runs in all (search,
    validation, landscape) on ``workers`` processes, and why: under ``"auto"`` decided once for
    the job by the work to do (:func:`ncs_fsm.simulate.decide_engine`, on the code of the
    evaluations: no probes, no logs; ``d`` the scenario's diagram when the caller has built
    it); any other engine as it is, with no reason."""
    if scenario.engine != "auto":
        return scenario, ""
    d = scenario.build() if d is None else d
    engine, why = decide_engine("auto", d, realisations * d.ticks, probes=False,
                                workers=workers)
    return replace(scenario, engine=engine), why


def scenario_from(spec: DiagramSpec, overrides: Mapping[str, Any], engine: str = "auto",
                  network: bool = True, horizon: float | None = None,
                  chunk: int = 4000) -> Scenario:
    return Scenario(spec, tuple(sorted(overrides.items())), engine, network, horizon, chunk)
