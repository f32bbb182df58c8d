"""Monte Carlo helpers: which runs diverged, and the mean and band of a signal over all runs.

A run **diverges** when its cost ``J`` is not a finite number or exceeds ``bound`` (default
:data:`DIVERGENCE_BOUND`, 1e6, the tuner's penalty), or when its logged plant output ``y`` has a
sample that is not finite or whose magnitude exceeds ``bound``. A diagram without a cost block
is judged on ``y`` alone, one without a logged ``y`` on ``J`` alone.

An :class:`Envelope` holds, per tick, the mean, the standard deviation (ddof = 1) and the
smallest and largest value of one signal over the runs that did not diverge. It is built chunk
by chunk (the chunks are merged with Chan's formula), so it needs memory for one chunk only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

DIVERGENCE_BOUND = 1e6

__all__ = ["DIVERGENCE_BOUND", "Envelope", "EnvelopeSum", "diverged_runs", "finite_means",
           "mean_interval", "run_warnings", "shape_text"]


def diverged_runs(cost: np.ndarray | None, y: np.ndarray | None,
                  bound: float = DIVERGENCE_BOUND) -> np.ndarray:
    """Boolean mask of shape (runs,): ``cost`` is J per run, shape (runs,) (None: no cost
    block), ``y`` the plant output, shape (runs, ticks) (None: not logged)."""
    if cost is None and y is None:
        raise ValueError("need J or y to judge divergence")
    n = cost.shape[0] if cost is not None else y.shape[0]  # type: ignore[union-attr]
    bad = np.zeros(n, dtype=bool)
    with np.errstate(invalid="ignore"):
        if cost is not None:
            bad |= ~np.isfinite(cost) | (cost > bound)
        if y is not None and y.shape[1]:
            bad |= ~np.isfinite(y).all(axis=1) | (np.abs(y) > bound).any(axis=1)
    return bad


def mean_interval(j: np.ndarray) -> tuple[float, float, tuple[float, float]]:
    """Mean, standard deviation (ddof = 1) and normal 95 % interval of the mean of ``j`` (over
    all its values; NaN interval for one value)."""
    n = j.size
    with np.errstate(all="ignore"):
        mean = float(np.mean(j))
        std = float(np.std(j, ddof=1)) if n > 1 else (0.0 if np.isfinite(mean) else math.nan)
        half = 1.96 * std / math.sqrt(n) if n > 1 else math.nan
    return mean, std, (mean - half, mean + half)


def finite_means(per_run: Mapping[str, np.ndarray]) -> tuple[dict[str, float],
                                                              dict[str, float]]:
    """Per metric, the mean and standard deviation over the runs where it is finite."""
    means, stds = {}, {}
    with np.errstate(all="ignore"):
        for k, v in per_run.items():
            ok = v[np.isfinite(v)]
            means[k] = float(np.mean(ok)) if ok.size else math.nan
            stds[k] = float(np.std(ok, ddof=1)) if ok.size > 1 else math.nan
    return means, stds


def run_warnings(diverged: int, runs: int, bound: float,
                 overflow: Mapping[str, int]) -> list[str]:
    """The warnings of a simulation: runs that diverged, packets a queue or frame lost."""
    out = []
    if diverged:
        out.append(f"{diverged} of {runs} run(s) diverged (J not finite or above {bound:g}, or "
                   "|y| above it): the loop is unstable with these settings; the means include "
                   "those runs")
    out += [f"{name}: {k} packet(s) lost to a full queue or frame over {runs} run(s); "
            "raise its size parameter (e.g. queue_size, out_width)"
            for name, k in overflow.items() if k]
    return out


@dataclass(frozen=True, eq=False)
class Envelope:
    """Mean, std, min and max per tick of one signal over ``runs`` runs (shape (ticks,))."""

    mean: np.ndarray
    std: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    runs: int

    def __repr__(self) -> str:
        return f"Envelope(runs={self.runs}, ticks={self.mean.size})"


def block_stats(x: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Runs, mean and sum of squared deviations of the runs ``x`` (runs, ticks)."""
    mb = x.mean(axis=0)
    return x.shape[0], mb, ((x - mb) ** 2).sum(axis=0)


class EnvelopeSum:
    """Accumulates an :class:`Envelope` chunk by chunk."""

    def __init__(self, ticks: int):
        self.n = 0
        self.mean = np.zeros(ticks)
        self.m2 = np.zeros(ticks)
        self.lo = np.full(ticks, np.inf)
        self.hi = np.full(ticks, -np.inf)

    def add(self, x: np.ndarray) -> None:
        """Add the runs ``x`` of shape (runs, ticks)."""
        if x.shape[0] == 0:
            return
        self.merge(*block_stats(x))
        self.bound(x.min(axis=0), x.max(axis=0))

    def merge(self, nb: int, mb: np.ndarray, m2b: np.ndarray) -> None:
        """Add a block of ``nb`` runs given by its mean and sum of squared deviations."""
        if nb == 0:
            return
        na, n = self.n, self.n + nb
        delta = mb - self.mean
        self.mean = self.mean + delta * (nb / n)
        self.m2 = self.m2 + m2b + delta * delta * (na * nb / n)
        self.n = n

    def bound(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Widen the band to ``lo`` .. ``hi`` (exact in any order)."""
        self.lo = np.minimum(self.lo, lo)
        self.hi = np.maximum(self.hi, hi)

    def result(self) -> Envelope:
        ticks = self.mean.size
        if self.n == 0:
            nan = np.full(ticks, np.nan)
            return Envelope(nan, nan.copy(), nan.copy(), nan.copy(), 0)
        std = np.sqrt(self.m2 / (self.n - 1)) if self.n > 1 else np.zeros(ticks)
        return Envelope(self.mean, std, self.lo, self.hi, self.n)


def shape_text(arrays: dict[str, np.ndarray]) -> str:
    """``{r: (1, 3000), y: (1, 3000)}`` for a repr."""
    return "{" + ", ".join(f"{k}: {tuple(v.shape)}" for k, v in arrays.items()) + "}"
