"""The progress phases of ``ncs-fsm tune`` and what it writes in ``--out``.

``--out DIR`` holds:

- ``tune.json``: the tuned gains, E[J] on the fresh validation seeds with its standard deviation
  and 95 % interval, the in-sample minimum, the counts of diverged candidates and runs, the
  settings and scenario, and the history of the search (one entry per generation);
- ``history.csv``: the same history as a table (generation, best_J, mean_J, best_kp, best_ki,
  evaluated, diverged);
- ``convergence.png`` and, with ``--landscape N``, ``landscape.png`` and ``landscape.csv``
  (E[J] per grid point on the first ``--landscape-runs`` search seeds);
- ``validation/``: the validation runs simulated again with full logs (the tuned gains on the
  same fresh seeds, so the mean J of its ``runs.csv`` is the E[J] of ``tune.json``), with the
  files and figures of ``simulate --out``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from .progress import ProgressBar, RateProgress, Throughput


class TunePhases:
    """Progress bars for the search (in generations, with the realisations per second) and the
    validation (in runs)."""

    def __init__(self, optimizer: str, evaluations: int, validation_runs: int,
                 runs_per_candidate: int = 1):
        self.search: ProgressBar | None = ProgressBar(f"tune ({optimizer})", evaluations,
                                                      "generations")
        self.valid: ProgressBar | None = None
        self.done = 0  # generations recorded
        self.validation_runs = validation_runs
        self.rate = Throughput()
        self.runs_per_candidate = runs_per_candidate

    def search_step(self, done: int, total: int) -> None:
        if self.search is not None and total:
            self.search.update_to(self.done + done / total)

    def generation(self, gen: Any) -> None:
        self.done = gen.index + 1
        if self.search is not None:
            rate = self.rate.add(gen.evaluated * self.runs_per_candidate)
            self.search.note(f"best {gen.best:.4f} at Kp={gen.best_gains[0]:.4f} "
                             f"Ki={gen.best_gains[1]:.4f}, {rate}")
            self.search.update_to(self.done)

    def validation_step(self, done: int, total: int) -> None:
        if self.search is not None:
            self.search.close()
            self.search = None
        if self.valid is None:
            self.valid = ProgressBar("tune: validation", self.validation_runs, "runs")
            self._valid_rate = RateProgress(self.valid)
        self._valid_rate(done, total)

    def close(self) -> None:
        for bar in (self.search, self.valid):
            if bar is not None:
                bar.close()
        self.search = self.valid = None


def landscape_phase(make: Callable[[list[int]], Any], args: argparse.Namespace, res: Any
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """E[J] on the grid, with progress; the last value counts the grid points that diverged."""
    from ..tune.ga import landscape, search_seeds

    n = args.landscape
    with ProgressBar("tune: landscape", n * n, "grid points") as bar:
        ev = make(search_seeds(args.seed, min(args.runs, args.landscape_runs)))
        ev.progress = bar.callback
        try:
            kp, ki, j, bad = landscape(ev, args.bounds, n)
        finally:
            ev.close()
    return kp, ki, j, int(bad.sum())


def write_tune(out_dir: str, res: Any, result: dict[str, Any],
               land: tuple[np.ndarray, np.ndarray, np.ndarray, int] | None, scenario: Any,
               args: argparse.Namespace, executor: Any = None) -> list[str]:
    """Everything ``tune --out`` writes (see the module text); returns the paths."""
    from ..analysis import plots
    from ..analysis.export import write_csv, write_json
    from ..simulate import PAPER_GAINS, simulate
    from .sim import export_simulation

    paths = [write_json(os.path.join(out_dir, "tune.json"), result)]
    hist = res.history_table()
    p = os.path.join(out_dir, "history.csv")
    write_csv(p, hist)
    paths.append(p)
    paths.append(plots.convergence(
        os.path.join(out_dir, "convergence.png"), hist["best_J"], hist["mean_J"],
        f"{args.optimizer.upper()}, pop {args.pop}, M = {args.runs} seeds"))
    if land is not None:
        kp, ki, j, _ = land
        kk, ii = np.meshgrid(kp, ki)
        p = os.path.join(out_dir, "landscape.csv")
        write_csv(p, {"kp": kk.ravel(), "ki": ii.ravel(), "E_J": j.ravel()})
        paths.append(p)
        paths.append(plots.landscape(
            os.path.join(out_dir, "landscape.png"), kp, ki, j, (res.kp, res.ki), PAPER_GAINS,
            f"E[J] over a {args.landscape}x{args.landscape} grid, "
            f"{min(args.runs, args.landscape_runs)} seeds per point"))
    with ProgressBar("tune: validation runs for the files", res.validation_runs,
                     "runs") as bar:
        sim = simulate(scenario.spec, kp=res.kp, ki=res.ki, runs=res.validation_runs,
                       seed=res.validation_seed, sets=dict(scenario.overrides),
                       network=scenario.network, horizon=scenario.horizon,
                       engine=scenario.engine, progress=RateProgress(bar), executor=executor)
    title = (f"tuned Kp={res.kp:.4f}, Ki={res.ki:.4f}, the {res.validation_runs} validation "
             "runs")
    what = ("the validation runs of tune: the tuned gains on the fresh seeds; the mean J over "
            "these runs is the E[J] of ../tune.json (diverging runs there score the penalty)")
    paths += export_simulation(os.path.join(out_dir, "validation"), sim, title, {"what": what})
    return paths
