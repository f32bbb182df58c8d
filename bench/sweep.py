"""Realisations per second of one sweep run serially, on local worker processes and on a local
Dask cluster (when Dask is installed), side by side in one run, with the scaling efficiency
against the core count and Dask's overhead against local processes at the same number of
workers (issue #16's goal: under 10 %). Every backend must give the same rows (checked).

    python bench/sweep.py [--workers N] [--points P] [--runs R] [--horizon H]
                          [--engine compiled|batch] [--rounds K]

Start-up and sweep are timed apart, in wall time and in CPU seconds of this process and its
children (the pool's or the cluster's workers: with ``psutil`` when it is importable, as it is
with Dask; without it, this process only, and the line says so), the latter less sensitive to
other load on the machine. Start-up: the executor (the forked pool, or the Dask
cluster: scheduler, worker processes, their imports) and a warm-up that loads the diagram's
engine code in every worker (for the compiled engine numba's on-disk cache: the time printed per
worker says whether it loaded or compiled; forked local workers inherit the parent's loaded
code). Sweep: ``K`` rounds on the already running executor, the median printed, each round the
whole grid with no point cache. A job is a whole point (``--runs`` realisations), so the
per-job cost of the layer is amortised over a point's runs, the same on every backend.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time
from typing import Any

from ncs_fsm.analysis.execution import Executor, LocalExecutor, open_executor
from ncs_fsm.analysis.execution_dask import available
from ncs_fsm.sweep import parse_axis, sweep


def _warm(engine: str, horizon: float) -> float:
    """Simulate one short run on ``engine`` (loads its code); the seconds it took (the compiled
    engine: the seconds spent loading or compiling its code)."""
    from ncs_fsm.engine.jit.run import STATS
    from ncs_fsm.simulate import simulate

    t0 = time.perf_counter()
    before = STATS.compile_s
    simulate(runs=2, horizon=horizon, engine=engine)
    return time.perf_counter() - t0 if engine != "compiled" else STATS.compile_s - before


def _jit_state() -> tuple[float, str]:
    """This process's seconds spent loading or compiling compiled code, and its cache folder."""
    from ncs_fsm.engine.jit.cache import cache_dir
    from ncs_fsm.engine.jit.run import STATS

    return STATS.compile_s, str(cache_dir())


try:
    import psutil  # not a dependency of ncs_fsm: it comes with distributed (ncs_fsm[dask])
except ImportError:
    psutil = None
CPU_HOW = ("parent + workers (psutil)" if psutil is not None else
           "parent only: install psutil to count the workers")


def _cpu() -> float:
    """CPU seconds of this process and, with psutil, its children (the pool or the cluster's
    workers, alive through a round). Without psutil only this process is counted:
    ``os.times()`` counts children only once they have exited, and the workers outlive a
    round."""
    if psutil is None:
        t = os.times()
        return t.user + t.system
    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for child in me.children(recursive=True):
        with contextlib.suppress(psutil.Error):
            total += sum(child.cpu_times()[:2])
    return total


def _start(name: str, workers: int, engine: str, horizon: float) -> tuple[Executor, float, str]:
    t0 = time.perf_counter()
    if name.startswith("dask"):
        ex = open_executor(dask_workers=workers)
        ex.on_every_worker(lambda: _warm(engine, horizon))  # type: ignore[attr-defined]
        state = ex.on_every_worker(_jit_state)  # type: ignore[attr-defined]
        note = "code load per worker " + ", ".join(f"{v[0]:.1f} s" for v in state.values())
        if engine == "compiled":
            note += f" from {sorted({v[1] for v in state.values()})}"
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
    cpu_rates: dict[str, float] = {}
    startups: dict[str, float] = {}
    ref = None
    for name in backends:
        workers = 1 if name == "serial" else args.workers
        ex, startup, note = _start(name, workers, args.engine, args.horizon)
        walls, cpus = [], []
        try:
            for _ in range(args.rounds):
                t1, c1 = time.perf_counter(), _cpu()
                res = sweep(None, axes, **kw, executor=ex)
                walls.append(time.perf_counter() - t1)
                cpus.append(_cpu() - c1)
                rows = json.dumps(res.rows, allow_nan=True)
                ref = ref or rows
                if rows != ref:
                    raise SystemExit(f"{name}: the rows differ from the serial ones")
        finally:
            if name.startswith("dask") and args.engine == "compiled":
                after = ex.on_every_worker(_jit_state)  # type: ignore[attr-defined]
                note += "; after the sweep " + ", ".join(
                    f"{v[0]:.1f} s" for v in after.values())
            ex.close()
        dt = statistics.median(walls)
        cpu = statistics.median(cpus)
        rates[name] = n / dt
        cpu_rates[name] = n / cpu
        startups[name] = startup
        eff = rates[name] / rates["serial"] / min(workers, cores)
        print(f"{name:>9}: start-up {startup:5.1f} s ({note}); sweep {dt:6.2f} s (median of "
              f"{', '.join(f'{w:.2f}' for w in walls)}) = {rates[name]:7.1f} runs/s, scaling "
              f"efficiency {eff:5.1%} of {min(workers, cores)} core(s); CPU {cpu:.1f} s "
              f"({CPU_HOW}) = {n / cpu:.0f} runs per CPU-s; same rows as serial")
    if len(rates) == 3:
        loc, dsk = list(rates.values())[1:]
        cloc, cdsk = list(cpu_rates.values())[1:]
        sl, sd = list(startups.values())[1:]
        print(f"Dask overhead against local processes, {args.workers} workers, sweep only "
              f"(start-up excluded: local {sl:.1f} s, Dask {sd:.1f} s): {1 - dsk / loc:+.1%} in "
              f"runs/s (goal < 10 %), {1 - cdsk / cloc:+.1%} in runs per CPU-s (the wall figure "
              "needs a quiet machine: compare the load averages)")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
