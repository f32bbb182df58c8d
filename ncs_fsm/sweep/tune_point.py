"""``sweep --tune``: the PI gains tuned at every point of the grid, then E[J] at them.

A tuned point is one job of the execution layer (:func:`run_tune_point`): in the job's process,
serially, the search of :mod:`ncs_fsm.tune.ga` (pymoo's GA, or scipy's differential evolution)
runs on the diagram with the point's parameters fixed, then the sweep's ``runs`` realisations
are simulated at the gains found, and the point's row is made from them as for fixed gains.

**Common random numbers, twice.** The search at every point uses the same settings: the same M
search seeds (``search_seeds(S, M)``, the seeds ``ncs-fsm tune --seed S --runs M`` uses) and
the same seed S of the optimiser's own random stream. So two points' searches differ by the
points' parameters only, and a point's tuned gains are exactly the gains ``ncs-fsm tune --seed S``
finds with the same settings and the point's parameters as ``--set`` (tested). S defaults to
the sweep's seed + 1: the search seeds are then another stream than the sweep's run seeds (the
mixer's inputs of the two streams differ; tests check the two sets are disjoint for the
defaults), so the E[J] of a tuned point is measured on realisations the search did not see:
the same run seeds at every point, and as in a sweep at fixed gains. The tuner's own validation
on fresh seeds is not run (the sweep's runs take its place).

The work of one point is bounded by its settings (each at most ``max_runs``); the work of the
whole sweep by :data:`MAX_SWEEP_REALISATIONS` (``max_sweep_realisations``), counting
``pop x (generations + 1) x M`` search realisations per tuned point.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from ..tune.ga import Bounds, check_settings, run_de, run_ga, search_realisations, search_seeds
from ..tune.objective import PENALTY, LaneEvaluator, scenario_from
from .run import ChunkJob, ChunkResult, run_chunk

__all__ = ["DEFAULT_BOUNDS", "TuneJob", "TuneSettings", "TunedResult", "run_tune_point"]

DEFAULT_BOUNDS: Bounds = ((0.0, 0.5), (0.0, 0.3))  # as ``ncs-fsm tune --bounds`` (its default)


@dataclass(frozen=True)
class TuneSettings:
    """The settings of the search at every point (the defaults are ``ncs-fsm tune``'s)."""

    bounds: Bounds = DEFAULT_BOUNDS
    optimizer: str = "ga"
    pop_size: int = 24
    generations: int = 15
    runs: int = 16  # M: search seeds per candidate, the same for all candidates and points
    seed: int | None = None  # of the search seeds and the optimiser; None: the sweep's + 1

    def check(self) -> None:
        """ParameterError naming the setting (``tune.pop_size must be ...``)."""
        if self.optimizer not in ("ga", "de"):
            raise ParameterError(f"tune optimizer must be 'ga' or 'de', not {self.optimizer!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int)):
            raise ParameterError(f"tune seed must be a whole number, got {self.seed!r}")
        try:
            check_settings(self.bounds, self.pop_size, self.generations, self.runs, 1)
        except ParameterError as exc:
            raise ParameterError(f"tune {exc}") from None

    def search_realisations(self) -> int:
        """An upper bound of the realisations one search simulates."""
        return search_realisations(self.pop_size, self.generations, self.runs)

    def as_dict(self) -> dict[str, Any]:
        return {"bounds": [list(b) for b in self.bounds], "optimizer": self.optimizer,
                "pop_size": self.pop_size, "generations": self.generations, "runs": self.runs,
                "seed": self.seed, "penalty": PENALTY}


@dataclass(frozen=True)
class TuneJob:
    """One tuned point: the search, then ``chunk`` (the sweep's runs) at the gains found."""

    point: int
    chunk: ChunkJob  # its overrides are the point's, without the gains
    settings: TuneSettings
    pi: str  # the name of the diagram's pi block, whose kp and ki are tuned


@dataclass(frozen=True, eq=False)
class TunedResult:
    chunk: ChunkResult
    kp: float
    ki: float
    J_in_sample: float  # mean J of the best candidate on the search seeds (optimistic)
    candidates: int  # candidates evaluated in the search
    diverged_candidates: int  # of them, with at least one diverging run (penalised)
    realisations: int  # simulated by the search


def run_tune_point(job: TuneJob) -> TunedResult:
    """Tune, then simulate (module level, so that worker processes can run it)."""
    c, st = job.chunk, job.settings
    t = c.target
    assert st.seed is not None  # sweep() resolves it
    scenario = dataclasses.replace(  # the charts as sweep() read them, as run_chunk builds
        scenario_from(t.spec, dict(t.overrides), engine=t.engine, network=t.network,
                      horizon=t.horizon), texts=t.texts)
    ev = LaneEvaluator(scenario, search_seeds(st.seed, st.runs))
    search = run_ga if st.optimizer == "ga" else run_de
    try:
        best, f_best, _, tracked = search(ev, st.bounds, st.pop_size, st.generations, st.seed,
                                          PENALTY)
    finally:
        ev.close()
    kp, ki = float(best[0]), float(best[1])
    gains = ((f"{job.pi}.kp", kp), (f"{job.pi}.ki", ki))
    res = run_chunk(dataclasses.replace(c, target=dataclasses.replace(
        t, overrides=t.overrides + gains)))
    return TunedResult(res, kp, ki, float(f_best), tracked.total[0], tracked.total[1],
                       ev.evaluations)


def tuned_row(row: dict[str, Any], res: TunedResult) -> dict[str, Any]:
    """The point's row with the tuned gains as its ``kp``, ``ki`` and what the search found."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        out[k] = v
        if k == "kp":
            out["kp"] = res.kp
        elif k == "ki":
            out["ki"] = res.ki
            out.update({"tune_J_in_sample": res.J_in_sample if math.isfinite(res.J_in_sample)
                        else None, "tune_candidates": res.candidates,
                        "tune_diverged_candidates": res.diverged_candidates,
                        "tune_realisations": res.realisations})
    return out
