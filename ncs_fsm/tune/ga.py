"""Tuning the PI gains: pymoo's GA (or scipy's differential evolution) on E[J].

The search minimises the mean J over M fixed seeds (common random numbers). Its in-sample
minimum is optimistic (the winner is partly the one that got lucky on those seeds), so the
reported E[J] is the best gains re-evaluated on fresh seeds never used in the search, with its
standard deviation and a 95 % interval.

A run that diverges (J not finite or above ``penalty``, 1e6) scores ``penalty``. A candidate with
at least one such run counts as diverged: each :class:`Generation` says how many of the
candidates evaluated in it diverged, and the population mean leaves them out.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..analysis.execution import Executor, check_backend, open_executor
from ..analysis.tables import num, text_table
from ..engine.random import MASK, derive_seeds, mix64
from ..errors import ParameterError, limit_exceeded
from ..simulate import MAX_RUNS
from .objective import PENALTY, Evaluator, LaneEvaluator, Scenario, decided

Bounds = tuple[tuple[float, float], tuple[float, float]]
MAX_LANDSCAPE = 201  # grid points per axis of the landscape
# candidates of one generation: pymoo's duplicate elimination compares every pair (an
# O(pop^2) float64 distance matrix), 5000^2 x 8 bytes = 200 MB at this bound (74.5 GiB at 100000)
MAX_POP = 5000


@dataclass(frozen=True)
class Generation:
    index: int
    best: float  # best mean J on the search seeds so far
    mean: float  # over the population's candidates that did not diverge (inf: none)
    best_gains: tuple[float, float]
    evaluated: int = 0  # candidates evaluated in this generation
    diverged: int = 0  # of them, candidates with at least one diverging run (penalised)


HISTORY_COLUMNS = ("generation", "best_J", "mean_J", "best_kp", "best_ki", "evaluated",
                   "diverged")


@dataclass(frozen=True, repr=False)
class TuneResult:
    kp: float
    ki: float
    J_in_sample: float  # mean J of the best candidate on the search seeds (optimistic)
    J_mean: float  # on fresh seeds
    J_std: float
    J_ci95: tuple[float, float]
    validation_runs: int
    evaluations: int  # realisations simulated, search and validation
    seconds: float
    history: tuple[Generation, ...]
    optimizer: str
    settings: dict[str, object] = field(default_factory=dict)
    validation_diverged: int = 0  # validation runs that diverged (scored ``penalty``)
    evaluated_candidates: int = 0  # in the search
    diverged_candidates: int = 0  # of them, with at least one diverging run
    validation_seed: int = 0  # the seed whose derived seeds are the validation seeds

    def as_dict(self, history: bool = True) -> dict[str, object]:
        out: dict[str, object] = {
            "kp": self.kp, "ki": self.ki, "J_mean": self.J_mean, "J_std": self.J_std,
            "J_ci95": list(self.J_ci95), "J_in_sample": self.J_in_sample,
            "validation_runs": self.validation_runs,
            "validation_diverged": self.validation_diverged,
            "validation_seed": self.validation_seed,
            "evaluated_candidates": self.evaluated_candidates,
            "diverged_candidates": self.diverged_candidates,
            "evaluations": self.evaluations, "seconds": self.seconds,
            "optimizer": self.optimizer, "generations": len(self.history), **self.settings}
        if history:
            out["history"] = [asdict(g) for g in self.history]
        return out

    def history_table(self) -> dict[str, np.ndarray]:
        """The search history as columns (:data:`HISTORY_COLUMNS`), one row per generation."""
        h = self.history
        return {"generation": np.array([g.index for g in h], dtype=np.int64),
                "best_J": np.array([g.best for g in h]),
                "mean_J": np.array([g.mean for g in h]),
                "best_kp": np.array([g.best_gains[0] for g in h]),
                "best_ki": np.array([g.best_gains[1] for g in h]),
                "evaluated": np.array([g.evaluated for g in h], dtype=np.int64),
                "diverged": np.array([g.diverged for g in h], dtype=np.int64)}

    def __repr__(self) -> str:
        return (f"TuneResult(optimizer={self.optimizer!r}, kp={self.kp:.6g}, ki={self.ki:.6g}, "
                f"J_mean={self.J_mean:.6g}, validation_runs={self.validation_runs}, "
                f"generations={len(self.history)}, evaluations={self.evaluations}, "
                f"diverged_candidates={self.diverged_candidates})")

    def summary(self) -> str:
        """A readable table of the result (returned, not printed)."""
        spread = (f"{num(self.J_mean)} +- {num(self.J_std)} (95 % CI [{num(self.J_ci95[0])}, "
                  f"{num(self.J_ci95[1])}])" if self.validation_runs > 1
                  else f"{num(self.J_mean)} (no interval from one run)")
        lines = [f"{self.optimizer.upper()}: Kp = {self.kp:.4f}, Ki = {self.ki:.4f}",
                 f"E[J] on {self.validation_runs} fresh seeds = {spread}; "
                 f"{self.validation_diverged} of them diverged",
                 f"in-sample mean J on the search seeds (optimistic) = {num(self.J_in_sample)}",
                 f"{self.diverged_candidates} of {self.evaluated_candidates} candidates "
                 "evaluated diverged (penalised)",
                 f"{self.evaluations} realisations in {self.seconds:.1f} s", ""]
        rows = [[str(g.index), num(g.best), num(g.mean), num(g.best_gains[0]),
                 num(g.best_gains[1]), str(g.evaluated), str(g.diverged)] for g in self.history]
        lines.append(text_table(["generation", "best J", "mean J", "best Kp", "best Ki",
                                 "evaluated", "diverged"], rows))
        return "\n".join(lines)


def search_seeds(seed: int, m: int) -> list[int]:
    return derive_seeds(seed, m)


VALIDATION_SALT = 0x5EED_F00D_C0FFEE


def validation_seed(seed: int) -> int:
    """``simulate(seed=validation_seed(s), runs=n)`` runs exactly the validation realisations."""
    return seed ^ VALIDATION_SALT


def fresh_seeds(seed: int, n: int) -> list[int]:
    """Seeds disjoint from the search seeds (derived from another stream of the user seed)."""
    return derive_seeds(validation_seed(seed), n)


class _Tracked:
    """Wraps an evaluator: remembers which candidates diverged, counts them per generation."""

    def __init__(self, ev: Evaluator, penalty: float):
        self.ev, self.penalty = ev, penalty
        self.flags: dict[bytes, bool] = {}
        self.new = [0, 0]  # evaluated, diverged since the last generation was recorded
        self.total = [0, 0]

    def evaluate(self, gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(np.asarray(gains, dtype=np.float64))
        j = self.ev.evaluate(gains)
        bad = np.asarray((j >= self.penalty).any(axis=1), dtype=bool)
        for x, b in zip(gains, bad.tolist(), strict=True):
            self.flags[x.tobytes()] = b
        for acc in (self.new, self.total):
            acc[0] += int(bad.size)
            acc[1] += int(bad.sum())
        return j

    def diverged(self, gains: np.ndarray) -> np.ndarray:
        g = np.asarray(gains, dtype=np.float64)
        return np.array([self.flags.get(x.tobytes(), False) for x in g], dtype=bool)

    def take(self) -> tuple[int, int]:
        out = (self.new[0], self.new[1])
        self.new = [0, 0]
        return out


def _record(history: list[Generation], gains: np.ndarray, f: np.ndarray, tracked: _Tracked,
            progress: Callable[[Generation], None] | None) -> None:
    i = int(np.argmin(f))
    ok = (f < tracked.penalty) & ~tracked.diverged(gains)
    best = float(f[i])
    prev = history[-1] if history else None
    if prev is not None and prev.best <= best:
        best, bg = prev.best, prev.best_gains
    else:
        bg = (float(gains[i, 0]), float(gains[i, 1]))
    evaluated, diverged = tracked.take()
    gen = Generation(len(history), best, float(np.mean(f[ok])) if ok.any() else math.inf, bg,
                     evaluated, diverged)
    history.append(gen)
    if progress is not None:
        progress(gen)


def optimizer_seed(seed: int) -> int:
    """The seed given to pymoo and scipy, which take 0 to 2**32 - 1 only: the user's seed when
    it is one of those (the results of every such seed stay as they were), else one derived
    from it (a negative or larger seed is as good as any other)."""
    return seed if 0 <= seed < 1 << 32 else mix64(seed & MASK) >> 32


def run_ga(evaluator: Evaluator, bounds: Bounds, pop_size: int, generations: int, seed: int,
           penalty: float, progress: Callable[[Generation], None] | None = None
           ) -> tuple[np.ndarray, float, list[Generation], _Tracked]:
    """pymoo's GA; its problem evaluates the whole population in one vectorised call."""
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    history: list[Generation] = []
    tracked = _Tracked(evaluator, penalty)

    class _Problem(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=2, n_obj=1, xl=np.array([b[0] for b in bounds]),
                             xu=np.array([b[1] for b in bounds]))

        def _evaluate(self, x: np.ndarray, out: dict[str, object], *args: object,
                      **kwargs: object) -> None:
            out["F"] = tracked.evaluate(x).mean(axis=1)

    class _Track(Callback):
        def notify(self, algorithm: object) -> None:
            pop = algorithm.pop  # type: ignore[attr-defined]
            _record(history, pop.get("X"), pop.get("F")[:, 0], tracked, progress)

    res = minimize(_Problem(), GA(pop_size=pop_size, eliminate_duplicates=True),
                   ("n_gen", generations), seed=optimizer_seed(seed), callback=_Track(),
                   verbose=False)
    best = np.asarray(res.X, dtype=np.float64).reshape(2)
    return best, float(np.asarray(res.F).reshape(-1)[0]), history, tracked


def run_de(evaluator: Evaluator, bounds: Bounds, pop_size: int, generations: int, seed: int,
           penalty: float, progress: Callable[[Generation], None] | None = None
           ) -> tuple[np.ndarray, float, list[Generation], _Tracked]:
    """scipy's differential evolution, vectorised, as a cross-check of the GA."""
    from scipy.optimize import differential_evolution

    history: list[Generation] = []
    tracked = _Tracked(evaluator, penalty)
    last: dict[str, np.ndarray] = {}

    def f(x: np.ndarray) -> np.ndarray:
        gains = np.asarray(x, dtype=np.float64).T  # scipy passes (n_var, S)
        vals = tracked.evaluate(gains).mean(axis=1)
        last["x"], last["f"] = gains, vals
        return vals

    def cb(*args: object, **kwargs: object) -> None:
        if "x" in last:
            _record(history, last["x"], last["f"], tracked, progress)

    per = max(1, pop_size // 2)  # scipy's popsize is per variable
    res = differential_evolution(f, bounds=list(bounds), popsize=per, maxiter=generations,
                                 seed=optimizer_seed(seed), vectorized=True, updating="deferred",
                                 polish=False, tol=0.0, callback=cb)
    return np.asarray(res.x, dtype=np.float64), float(res.fun), history, tracked


def validate(evaluator_factory: Callable[[list[int]], Evaluator], gains: np.ndarray,
             seeds: list[int], progress: Callable[[int, int], None] | None = None
             ) -> tuple[float, float, tuple[float, float], np.ndarray]:
    """Mean, std and 95 % interval of J at ``gains`` on ``seeds``, and the J of each seed."""
    ev = evaluator_factory(seeds)
    if progress is not None and hasattr(ev, "progress"):
        ev.progress = progress
    try:
        j = ev.evaluate(gains.reshape(1, 2))[0]
    finally:
        close = getattr(ev, "close", None)
        if close is not None:
            close()
    mean = float(np.mean(j))
    std = float(np.std(j, ddof=1)) if j.size > 1 else 0.0
    half = 1.96 * std / math.sqrt(j.size) if j.size > 1 else math.nan
    return mean, std, (mean - half, mean + half), j


def landscape(evaluator: Evaluator, bounds: Bounds, n: int, penalty: float = PENALTY
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """E[J] on an n x n grid of (Kp, Ki), for the landscape figure (``j[i_ki, i_kp]``), and
    which grid points had a diverging run (same shape)."""
    if not 2 <= n <= MAX_LANDSCAPE:
        raise ParameterError(f"landscape grid of {n} points per axis: needs at least 2; "
                             + limit_exceeded("max_landscape", MAX_LANDSCAPE))
    kp = np.linspace(bounds[0][0], bounds[0][1], n)
    ki = np.linspace(bounds[1][0], bounds[1][1], n)
    kk, ii = np.meshgrid(kp, ki)
    gains = np.column_stack([kk.ravel(), ii.ravel()])
    lanes = evaluator.evaluate(gains)
    bad = (lanes >= penalty).any(axis=1).reshape(n, n)
    return kp, ki, lanes.mean(axis=1).reshape(n, n), bad


def check_settings(bounds: Bounds, pop_size: int, generations: int, runs: int,
                   validation_runs: int) -> None:
    for name, v in (("pop_size", pop_size), ("generations", generations), ("runs", runs),
                    ("validation_runs", validation_runs)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ParameterError(f"{name} must be a whole number >= 1, got {v!r}")
        if v > MAX_RUNS:
            raise ParameterError(f"{name}: " + limit_exceeded("max_runs", MAX_RUNS, f"{v}"))
    if pop_size > MAX_POP:
        raise ParameterError("pop_size: " + limit_exceeded(
            "max_pop", MAX_POP, f"{pop_size} candidates per generation (pymoo compares every "
            "pair of them)"))
    if pop_size * runs > MAX_RUNS:  # one generation is P*M lanes, held at once
        raise ParameterError("pop_size x runs: " + limit_exceeded(
            "max_runs", MAX_RUNS, f"{pop_size} candidates x {runs} search seeds: the lanes "
            "of one generation, held at once"))
    for (lo, hi), name in zip(bounds, ("kp", "ki"), strict=True):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"bounds of {name}: need finite min < max, got ({lo}, {hi})")


def tune(make_evaluator: Callable[[list[int]], Evaluator] | Scenario, bounds: Bounds, *,
         optimizer: str = "ga", pop_size: int = 24, generations: int = 15, runs: int = 16,
         validation_runs: int = 400, seed: int = 0, penalty: float = PENALTY,
         progress: Callable[[Generation], None] | None = None,
         validation_progress: Callable[[int, int], None] | None = None,
         search_progress: Callable[[int, int], None] | None = None, workers: int = 1,
         scheduler: str | None = None, dask_workers: int | None = None,
         executor: Executor | None = None) -> TuneResult:
    """Search, then validate on fresh seeds. ``progress(gen)`` after each generation;
    ``validation_progress(done, total)`` during the validation (set on the evaluator when it
    has a ``progress`` attribute, as :class:`LaneEvaluator` does).

    The first argument is a :class:`Scenario` (:func:`scenario_from`) or a factory
    ``make_evaluator(seeds)`` of evaluators. With a scenario, the evaluations run through the
    execution layer on ``executor`` (left open), or on one opened for this call from
    ``workers`` local processes, a Dask ``scheduler`` (``tcp://HOST:PORT``) or a local cluster
    of ``dask_workers`` (closed at the end); ``search_progress(done, total)`` then follows each
    evaluation of the search. The result is the same bits on any of them."""
    if optimizer not in ("ga", "de"):
        raise ParameterError(f"optimizer must be 'ga' or 'de', not {optimizer!r}")
    check_settings(bounds, pop_size, generations, runs, validation_runs)
    if not isinstance(make_evaluator, Scenario):
        if (workers, scheduler, dask_workers, executor) != (1, None, None, None):
            raise ParameterError("workers, scheduler, dask_workers and executor need a "
                                 "Scenario (scenario_from) instead of an evaluator factory")
        return _tune(make_evaluator, bounds, optimizer, pop_size, generations, runs,
                     validation_runs, seed, penalty, progress, validation_progress)
    check_backend(workers, scheduler, dask_workers, executor)
    with contextlib.ExitStack() as stack:
        if executor is None:
            executor = stack.enter_context(open_executor(workers, scheduler, dask_workers))
        ex = executor
        scenario, why = decided(make_evaluator, search_realisations(pop_size, generations, runs)
                                + validation_runs, ex.workers)

        def make(seeds: list[int]) -> LaneEvaluator:
            return LaneEvaluator(scenario, seeds, progress=search_progress, executor=ex)

        res = _tune(make, bounds, optimizer, pop_size, generations, runs, validation_runs,
                    seed, penalty, progress, validation_progress)
    res.settings.update(engine=scenario.engine, engine_reason=why)
    return res


def search_realisations(pop_size: int, generations: int, runs: int) -> int:
    """An upper bound of the realisations a search simulates (pop x (generations + 1) x M)."""
    return pop_size * (generations + 1) * runs


def _tune(make_evaluator: Callable[[list[int]], Evaluator], bounds: Bounds, optimizer: str,
          pop_size: int, generations: int, runs: int, validation_runs: int, seed: int,
          penalty: float, progress: Callable[[Generation], None] | None,
          validation_progress: Callable[[int, int], None] | None) -> TuneResult:
    t0 = time.perf_counter()
    ev = make_evaluator(search_seeds(seed, runs))
    search = run_ga if optimizer == "ga" else run_de
    try:
        best, f_best, history, tracked = search(ev, bounds, pop_size, generations, seed,
                                                penalty, progress)
    finally:
        close = getattr(ev, "close", None)
        if close is not None:
            close()
    evals = int(getattr(ev, "evaluations", 0))
    mean, std, ci, j = validate(make_evaluator, best, fresh_seeds(seed, validation_runs),
                                validation_progress)
    settings: dict[str, Any] = {"pop_size": pop_size, "generations": generations, "runs": runs,
                                "seed": seed, "bounds": [list(b) for b in bounds],
                                "penalty": penalty}
    return TuneResult(float(best[0]), float(best[1]), f_best, mean, std, ci, validation_runs,
                      evals + validation_runs, time.perf_counter() - t0, tuple(history),
                      optimizer, settings, int((j >= penalty).sum()), tracked.total[0],
                      tracked.total[1], validation_seed(seed))
