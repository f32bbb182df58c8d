"""Wall time of the documented paper tuning run, and evaluations (30 s realisations) per second.

The documented run (docs/paper-reproduction.md, section "Tuning") is

    ncs-fsm tune --seed 1 --workers 2

i.e. pymoo's GA, population 24, 15 generations, M = 16 common seeds per candidate, bounds
Kp in [0, 0.5], Ki in [0, 0.3], the best gains re-evaluated on 400 fresh seeds, batch engine.
This script runs exactly that through the API (no figures) and prints its wall time, the
evaluations per second, and the result. Goal (issue #5): <= 60 s on the 2-core machine.

    python bench/tune.py [--workers N] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import time

from ncs_fsm.simulate import load
from ncs_fsm.tune.ga import TuneResult, tune
from ncs_fsm.tune.objective import LaneEvaluator, scenario_from


def once(workers: int) -> tuple[float, TuneResult]:
    scenario = scenario_from(load(), {}, engine="batch")
    t0 = time.perf_counter()
    res = tune(lambda seeds: LaneEvaluator(scenario, seeds, workers=workers),
               ((0.0, 0.5), (0.0, 0.3)), optimizer="ga", pop_size=24, generations=15, runs=16,
               validation_runs=400, seed=1)
    return time.perf_counter() - t0, res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    times = []
    res: TuneResult | None = None
    for _ in range(args.repeats):
        t, res = once(args.workers)
        times.append(t)
    assert res is not None
    med = statistics.median(times)
    print("documented tuning run: GA pop 24 x 15 generations, M = 16 seeds, 400 validation seeds,"
          f" {args.workers} worker(s)")
    print(f"wall time: {med:.1f} s (median of {len(times)}; goal <= 60 s)")
    print(f"evaluations: {res.evaluations} realisations of 30 s -> "
          f"{res.evaluations / med:.0f} per second")
    print(f"result: Kp = {res.kp:.4f}, Ki = {res.ki:.4f}, "
          f"E[J] = {res.J_mean:.4f} +- {res.J_std:.4f} on fresh seeds")


if __name__ == "__main__":
    main()
