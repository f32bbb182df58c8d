"""Realisations per second of the paper loop (30 s of simulated time), on one core.

Measured with ``ncs_fsm.simulate`` (the same call ``ncs-fsm simulate`` makes):

* interpreted engine, one realisation per call (diagram build + run, what a single
  ``ncs-fsm simulate`` pays), and ``--runs`` realisations in one call (the build amortised);
* the same loop without the network (links replaced by wires), interpreted;
* for comparison, the batch engine with ``--batch-runs`` realisations side by side.

Every figure is the median over ``--repeats`` repeats. The process is pinned to one CPU and BLAS
threads are limited to one before numpy is imported.

    python bench/simulate.py
    python bench/simulate.py --repeats 7 --runs 20 --batch-runs 1000
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ncs_fsm.simulate import simulate  # noqa: E402


@dataclass(frozen=True)
class Figure:
    label: str
    realisations: int
    seconds: list[float]  # one per repeat

    @property
    def median_s(self) -> float:
        return statistics.median(self.seconds)

    @property
    def rate(self) -> float:
        return self.realisations / self.median_s


def pin_one_core() -> str:
    if hasattr(os, "sched_setaffinity") and hasattr(os, "sched_getaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity)"


def measure(label: str, realisations: int, repeats: int, call: Callable[[int], object]) -> Figure:
    call(0)  # warm-up: imports, chart compilation caches, first-touch allocations
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        call(r + 1)
        times.append(time.perf_counter() - t0)
    return Figure(label, realisations, times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per figure (median)")
    ap.add_argument("--runs", type=int, default=10,
                    help="realisations per call in the amortised interpreted figure")
    ap.add_argument("--batch-runs", type=int, default=500,
                    help="realisations per call with the batch engine (0: skip)")
    ap.add_argument("--horizon", type=float, default=30.0, help="simulated seconds")
    args = ap.parse_args(argv)
    where = pin_one_core()
    h = args.horizon

    figs = [
        measure("paper loop, interpreted, 1 realisation per call", 1, args.repeats,
                lambda s: simulate(horizon=h, seed=s, engine="interpreted")),
        measure(f"paper loop, interpreted, {args.runs} realisations per call", args.runs,
                args.repeats,
                lambda s: simulate(horizon=h, seed=s, runs=args.runs, engine="interpreted")),
        measure("network-free loop, interpreted, 1 realisation per call", 1, args.repeats,
                lambda s: simulate(horizon=h, seed=s, network=False, engine="interpreted")),
    ]
    if args.batch_runs > 0:
        figs.append(measure(f"paper loop, batch engine, {args.batch_runs} realisations per "
                            "call", args.batch_runs, args.repeats,
                            lambda s: simulate(horizon=h, seed=s, runs=args.batch_runs,
                                               engine="batch")))

    print(f"ncs_fsm simulate benchmark: {h:g} s horizon, base step 0.01 s, one core ({where}), "
          f"median of {args.repeats} repeats")
    width = max(len(f.label) for f in figs)
    for f in figs:
        spread = f"{min(f.seconds):.3f}-{max(f.seconds):.3f} s"
        print(f"  {f.label:<{width}}  {f.rate:9.2f} realisations/s   "
              f"({f.median_s:.3f} s per call; range {spread})")
    main_fig = figs[0]
    print(f"\nPaper loop, interpreted engine: {main_fig.rate:.2f} realisations/s "
          f"({1000 * main_fig.median_s:.0f} ms per 30 s realisation).")
    print(f"Network-free loop, interpreted engine: {figs[2].rate:.2f} realisations/s.")
    if args.batch_runs > 0:
        print(f"Paper loop, batch engine: {figs[-1].rate:.1f} realisations/s.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
