"""Tuning the PI gains: pymoo's GA (or scipy's differential evolution) on E[J].

The search minimises the mean J over M fixed seeds (common random numbers). Its in-sample
minimum is optimistic (the winner is partly the one that got lucky on those seeds), so the
reported E[J] is the best gains re-evaluated on fresh seeds never used in the search, with its
standard deviation and a 95 % interval.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..engine.random import derive_seeds
from .objective import Evaluator


@dataclass(frozen=True)
class Generation:
    index: int
    best: float
    mean: float  # over the candidates that were not penalised
    best_gains: tuple[float, float]


@dataclass(frozen=True)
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

    def as_dict(self) -> dict[str, object]:
        return {"kp": self.kp, "ki": self.ki, "J_mean": self.J_mean, "J_std": self.J_std,
                "J_ci95": list(self.J_ci95), "J_in_sample": self.J_in_sample,
                "validation_runs": self.validation_runs, "evaluations": self.evaluations,
                "seconds": self.seconds, "optimizer": self.optimizer,
                "generations": len(self.history), **self.settings}


def search_seeds(seed: int, m: int) -> list[int]:
    return derive_seeds(seed, m)


def fresh_seeds(seed: int, n: int) -> list[int]:
    """Seeds disjoint from the search seeds (derived from another stream of the user seed)."""
    return derive_seeds(seed ^ 0x5EED_F00D_C0FFEE, n)


def _record(history: list[Generation], gains: np.ndarray, f: np.ndarray, penalty: float,
            progress: Callable[[Generation], None] | None) -> None:
    i = int(np.argmin(f))
    ok = f < penalty
    best = float(f[i])
    prev = history[-1] if history else None
    if prev is not None and prev.best <= best:
        best, bg = prev.best, prev.best_gains
    else:
        bg = (float(gains[i, 0]), float(gains[i, 1]))
    gen = Generation(len(history), best, float(np.mean(f[ok])) if ok.any() else math.inf, bg)
    history.append(gen)
    if progress is not None:
        progress(gen)


def run_ga(evaluator: Evaluator, bounds: tuple[tuple[float, float], tuple[float, float]],
           pop_size: int, generations: int, seed: int, penalty: float,
           progress: Callable[[Generation], None] | None = None
           ) -> tuple[np.ndarray, float, list[Generation]]:
    """pymoo's GA; its problem evaluates the whole population in one vectorised call."""
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    history: list[Generation] = []

    class _Problem(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=2, n_obj=1, xl=np.array([b[0] for b in bounds]),
                             xu=np.array([b[1] for b in bounds]))

        def _evaluate(self, x: np.ndarray, out: dict[str, object], *args: object,
                      **kwargs: object) -> None:
            out["F"] = evaluator.evaluate(x).mean(axis=1)

    class _Track(Callback):
        def notify(self, algorithm: object) -> None:
            pop = algorithm.pop  # type: ignore[attr-defined]
            _record(history, pop.get("X"), pop.get("F")[:, 0], penalty, progress)

    res = minimize(_Problem(), GA(pop_size=pop_size, eliminate_duplicates=True),
                   ("n_gen", generations), seed=seed, callback=_Track(), verbose=False)
    best = np.asarray(res.X, dtype=np.float64).reshape(2)
    return best, float(np.asarray(res.F).reshape(-1)[0]), history


def run_de(evaluator: Evaluator, bounds: tuple[tuple[float, float], tuple[float, float]],
           pop_size: int, generations: int, seed: int, penalty: float,
           progress: Callable[[Generation], None] | None = None
           ) -> tuple[np.ndarray, float, list[Generation]]:
    """scipy's differential evolution, vectorised, as a cross-check of the GA."""
    from scipy.optimize import differential_evolution

    history: list[Generation] = []
    last: dict[str, np.ndarray] = {}

    def f(x: np.ndarray) -> np.ndarray:
        gains = np.asarray(x, dtype=np.float64).T  # scipy passes (n_var, S)
        vals = evaluator.evaluate(gains).mean(axis=1)
        last["x"], last["f"] = gains, vals
        return vals

    def cb(*args: object, **kwargs: object) -> None:
        if "x" in last:
            _record(history, last["x"], last["f"], penalty, progress)

    per = max(1, pop_size // 2)  # scipy's popsize is per variable
    res = differential_evolution(f, bounds=list(bounds), popsize=per, maxiter=generations,
                                 seed=seed, vectorized=True, updating="deferred", polish=False,
                                 tol=0.0, callback=cb)
    return np.asarray(res.x, dtype=np.float64), float(res.fun), history


def validate(evaluator_factory: Callable[[list[int]], Evaluator], gains: np.ndarray,
             seeds: list[int]) -> tuple[float, float, tuple[float, float], np.ndarray]:
    ev = evaluator_factory(seeds)
    j = ev.evaluate(gains.reshape(1, 2))[0]
    mean = float(np.mean(j))
    std = float(np.std(j, ddof=1)) if j.size > 1 else 0.0
    half = 1.96 * std / math.sqrt(j.size) if j.size > 1 else math.nan
    return mean, std, (mean - half, mean + half), j


def landscape(evaluator: Evaluator, bounds: tuple[tuple[float, float], tuple[float, float]],
              n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E[J] on an n x n grid of (Kp, Ki), for the landscape figure."""
    kp = np.linspace(bounds[0][0], bounds[0][1], n)
    ki = np.linspace(bounds[1][0], bounds[1][1], n)
    kk, ii = np.meshgrid(kp, ki)
    gains = np.column_stack([kk.ravel(), ii.ravel()])
    j = evaluator.evaluate(gains).mean(axis=1).reshape(n, n)
    return kp, ki, j


def tune(make_evaluator: Callable[[list[int]], Evaluator],
         bounds: tuple[tuple[float, float], tuple[float, float]], *, optimizer: str = "ga",
         pop_size: int = 24, generations: int = 15, runs: int = 16, validation_runs: int = 400,
         seed: int = 0, penalty: float = 1e6,
         progress: Callable[[Generation], None] | None = None) -> TuneResult:
    t0 = time.perf_counter()
    ev = make_evaluator(search_seeds(seed, runs))
    search = run_ga if optimizer == "ga" else run_de
    best, f_best, history = search(ev, bounds, pop_size, generations, seed, penalty, progress)
    evals = int(getattr(ev, "evaluations", 0))
    close = getattr(ev, "close", None)
    if close is not None:
        close()
    mean, std, ci, _ = validate(make_evaluator, best, fresh_seeds(seed, validation_runs))
    return TuneResult(float(best[0]), float(best[1]), f_best, mean, std, ci, validation_runs,
                      evals + validation_runs, time.perf_counter() - t0, tuple(history),
                      optimizer, {"pop_size": pop_size, "generations": generations,
                                  "runs": runs, "seed": seed,
                                  "bounds": [list(b) for b in bounds]})
