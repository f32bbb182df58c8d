"""What it costs that every sweep job carries the texts of all the charts (issue #16): the bytes
of a job, its pickling (pickle and unpickle, and the worker's memo digest of what it builds
from), and its transfer to a worker, against the run time of the job itself.

    python bench/sweep_jobs.py [--points 36] [--runs 200] [--engine auto|batch] [--rounds 7]

The jobs are the ones :func:`ncs_fsm.sweep.sweep` makes for the paper diagram over a grid of
``--points`` points (p_drop x delay_max) with ``--runs`` runs per point and the default
chunking (one job per point), caught by an executor that records them instead of running them.
Transfer: a batch of the same jobs, with and without their texts, sent to a trivial job function
(it returns the number of seeds) on a local pool of 2 forked workers and on a local Dask cluster
of 2 workers, interleaved, ``--rounds`` rounds; the per-job difference of the medians is what
the texts cost in transfer. Run time: two of the jobs run with :func:`~ncs_fsm.sweep.run.run_chunk`
in this process (CPU seconds; the engine that ran is printed). Figures are medians.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import pickle
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

from ncs_fsm.analysis.execution import Executor, LocalExecutor, content_digest, open_executor
from ncs_fsm.analysis.execution_dask import available
from ncs_fsm.sweep import parse_axis, sweep
from ncs_fsm.sweep.run import ChunkJob, run_chunk


class _Catch(Executor):
    """Records the jobs of a sweep and runs none (it stops the sweep with :class:`_Caught`)."""

    workers = 2

    def __init__(self) -> None:
        self.jobs: list[Any] = []

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            done: Callable[[int, Any], Any]) -> None:
        self.jobs = list(jobs)
        raise _Caught


class _Caught(Exception):
    pass


def sweep_jobs(points: int, runs: int, engine: str) -> list[ChunkJob]:
    side = max(1, round(points ** 0.5))
    axes = (parse_axis(f"p_drop=0:0.4:{side}"), parse_axis(f"delay_max=0:0.5:{points // side}"))
    catch = _Catch()
    with contextlib.suppress(_Caught):
        sweep(None, axes, runs=runs, engine=engine, executor=catch)
    return catch.jobs


def bare(job: ChunkJob) -> ChunkJob:
    return dataclasses.replace(job, target=dataclasses.replace(job.target, texts=()))


def n_seeds(job: ChunkJob) -> int:
    return len(job.seeds)


def cpu_each(fn: Callable[[], Any], n: int = 200) -> float:
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n


def pickling(job: ChunkJob) -> float:
    """CPU seconds to pickle and unpickle ``job`` and take the worker's memo digest."""
    def once() -> None:
        back = pickle.loads(pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))
        content_digest("build", back.target)
    return cpu_each(once)


def batch_seconds(ex: Executor, jobs: list[ChunkJob]) -> float:
    t0 = time.perf_counter()
    ex.run(n_seeds, jobs, lambda i, r: None)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=36)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--engine", default="auto")
    ap.add_argument("--rounds", type=int, default=7)
    a = ap.parse_args()
    jobs = sweep_jobs(a.points, a.runs, a.engine)
    plain = [bare(j) for j in jobs]
    job = jobs[0]
    texts = job.target.texts
    full, small = len(pickle.dumps(job, protocol=4)), len(pickle.dumps(plain[0], protocol=4))
    print(f"{len(jobs)} jobs of {len(job.seeds)} runs; {len(texts)} chart texts, "
          f"{sum(len(t) for _, t in texts)} characters")
    print(f"bytes per job (pickled): {full} with the texts, {small} without "
          f"(+{full - small})")
    pk = [(pickling(job), pickling(plain[0])) for _ in range(a.rounds)]
    with_t, without_t = (statistics.median(x[i] for x in pk) for i in (0, 1))
    print(f"pickle + unpickle + memo digest per job: {with_t * 1e6:.0f} us with the texts, "
          f"{without_t * 1e6:.0f} us without (CPU, median of {a.rounds})")
    transfer: dict[str, float] = {}
    backends = [("local pool, 2 workers", lambda: LocalExecutor(2))]
    if available():
        backends.append(("local Dask, 2 workers", lambda: open_executor(dask_workers=2)))
    for name, make in backends:
        with make() as ex:
            batch_seconds(ex, plain)  # start the workers
            rounds = [(batch_seconds(ex, jobs), batch_seconds(ex, plain))
                      for _ in range(a.rounds)]
        w, wo = (statistics.median(r[i] for r in rounds) for i in (0, 1))
        per = (w - wo) / len(jobs)
        transfer[name] = per
        print(f"{name}: a batch of {len(jobs)} trivial jobs {w * 1e3:.1f} ms with the texts, "
              f"{wo * 1e3:.1f} ms without: {per * 1e6:+.0f} us per job (wall, median of "
              f"{a.rounds})")
    cpu = []
    for j in jobs[:2]:
        t0 = time.process_time()
        res = run_chunk(j)
        cpu.append(time.process_time() - t0)
    run_s = min(cpu)  # the first may load the engine's code
    print(f"run time of a job ({res.engine}): {run_s:.2f} s CPU (min of {len(cpu)})")
    worst = max([with_t - without_t, *transfer.values()])
    print(f"the texts cost at most {worst * 1e6:.0f} us per job = "
          f"{100 * worst / run_s:.3f} % of its run time")


if __name__ == "__main__":
    main()
