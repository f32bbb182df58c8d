"""Realisations per second of one sweep run serially, on local worker processes and on a local
Dask cluster (when Dask is installed), side by side in one run, with the scaling efficiency
against the core count and Dask's overhead against local processes at the same number of
workers (issue #16's goal: under 10 %). Every backend must give the same rows (checked).

    python bench/sweep.py [--workers N] [--points P] [--runs R] [--horizon H]
                          [--engine compiled|batch] [--rounds K]

Start-up and sweep are timed apart. Start-up: the executor (the forked pool, or the Dask
cluster: scheduler, worker processes, their imports) and a warm-up that loads the diagram's
engine code in every worker (for the compiled engine numba's on-disk cache: the time printed per
worker says whether it loaded or compiled; forked local workers inherit the parent's loaded
code). Sweep: ``K`` rounds on the already running executor, the median printed, each round the
whole grid with no point cache. A job is a whole point (``--runs`` realisations), so the
per-job cost of the layer is amortised over a point's runs, the same on every backend.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

from ncs_fsm.analysis.execution import Executor, LocalExecutor, open_executor
from ncs_fsm.analysis.execution_dask import available
from ncs_fsm.sweep import parse_axis, sweep


def _warm(engine: str, horizon: float) -> float:
    """Simulate one short run on ``engine`` (loads its code); the seconds it took."""
    from ncs_fsm.engine.jit.run import STATS
    from ncs_fsm.simulate import simulate

    t0 = time.perf_counter()
    before = STATS.compile_s
    simulate(runs=2, horizon=min(horizon, 1.0), engine=engine)
    return time.perf_counter() - t0 if engine != "compiled" else STATS.compile_s - before


def _start(name: str, workers: int, engine: str, horizon: float) -> tuple[Executor, float, str]:
    t0 = time.perf_counter()
    if name.startswith("dask"):
        ex = open_executor(dask_workers=workers)
        loads = ex.on_every_worker(lambda: _warm(engine, horizon))  # type: ignore[attr-defined]
        note = "code load per worker " + ", ".join(f"{v:.1f} s" for v in loads.values())
    else:
        ex = LocalExecutor(workers)
        if workers > 1:  # fork the pool: a job per worker
            ex.run(abs, list(range(workers)), lambda i, r: None)
        note = "forked from the warm parent" if workers > 1 else "in this process"
    return ex, time.perf_counter() - t0, note


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--runs", type=int, default=250, help="realisations per point")
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--engine", default="compiled", choices=("compiled", "batch"))
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    axes = (parse_axis(f"p_drop=0:0.4:{args.points}"),)
    kw: dict[str, Any] = dict(runs=args.runs, horizon=args.horizon, engine=args.engine)
    n = args.points * args.runs
    cores = len(os.sched_getaffinity(0))
    print(f"sweep of {args.points} points x {args.runs} runs of {args.horizon:g} s, "
          f"{args.engine} engine, one job per point, {args.rounds} rounds; {cores} cores, "
          f"load average {os.getloadavg()[0]:.2f} at the start")
    t0 = time.perf_counter()
    secs = _warm(args.engine, args.horizon)  # the parent's own code load, before any fork
    print(f"parent: engine code loaded in {secs:.1f} s ({time.perf_counter() - t0:.1f} s)")
    backends = ["serial", f"local x{args.workers}"]
    if available():
        backends.append(f"dask x{args.workers}")
    else:
        print("(Dask not installed: pip install 'ncs_fsm[dask]' to time it too)")
    rates: dict[str, float] = {}
    ref = None
    for name in backends:
        workers = 1 if name == "serial" else args.workers
        ex, startup, note = _start(name, workers, args.engine, args.horizon)
        walls = []
        try:
            for _ in range(args.rounds):
                t1 = time.perf_counter()
                res = sweep(None, axes, **kw, executor=ex)
                walls.append(time.perf_counter() - t1)
                rows = json.dumps(res.rows, allow_nan=True)
                ref = ref or rows
                if rows != ref:
                    raise SystemExit(f"{name}: the rows differ from the serial ones")
        finally:
            ex.close()
        dt = statistics.median(walls)
        rates[name] = n / dt
        eff = rates[name] / rates["serial"] / min(workers, cores)
        print(f"{name:>9}: start-up {startup:5.1f} s ({note}); sweep {dt:6.2f} s (median of "
              f"{', '.join(f'{w:.2f}' for w in walls)}) = {rates[name]:7.1f} runs/s, scaling "
              f"efficiency {eff:5.1%} of {min(workers, cores)} core(s); same rows as serial")
    if len(rates) == 3:
        loc, dsk = list(rates.values())[1:]
        print(f"Dask overhead against local processes, {args.workers} workers: "
              f"{1 - dsk / loc:+.1%} (goal < 10 %)")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
