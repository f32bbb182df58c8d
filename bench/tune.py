"""Wall time of the documented paper tuning run, and evaluations (30 s realisations) per second.

The documented run (docs/paper-reproduction.md, section "Tuning") is

    ncs-fsm tune --seed 1 --workers 2

i.e. pymoo's GA, population 24, 15 generations, M = 16 common seeds per candidate, bounds
Kp in [0, 0.5], Ki in [0, 0.3], the best gains re-evaluated on 400 fresh seeds, batch engine.
This script runs exactly that through the API (no figures) and prints its wall time, the
evaluations per second, and the result, for each engine named (default: the batch engine, then
the compiled one, in the same run). The compiled engine's code is compiled (or loaded from the
cache) before the timing starts, and that time is printed apart. Goals: issue #5, <= 60 s on the
2-core machine; issue #14, the compiled engine at least 3x faster than the batch engine.

    python bench/tune.py [--workers N] [--repeats R] [--engines batch,compiled]
"""

from __future__ import annotations

import argparse
import statistics
import time

from ncs_fsm.simulate import load
from ncs_fsm.tune.ga import TuneResult, tune
from ncs_fsm.tune.objective import scenario_from


def once(workers: int, engine: str) -> tuple[float, TuneResult]:
    scenario = scenario_from(load(), {}, engine=engine)
    t0 = time.perf_counter()
    res = tune(scenario, ((0.0, 0.5), (0.0, 0.3)), workers=workers, optimizer="ga",
               pop_size=24, generations=15, runs=16, validation_runs=400, seed=1)
    return time.perf_counter() - t0, res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--engines", default="batch,compiled")
    args = ap.parse_args()
    print("documented tuning run: GA pop 24 x 15 generations, M = 16 seeds, 400 validation seeds,"
          f" {args.workers} worker(s)")
    walls: dict[str, float] = {}
    for engine in args.engines.split(","):
        if engine == "compiled":
            from ncs_fsm.engine.jit.run import compile_diagram

            d = scenario_from(load(), {}, engine="compiled").build()
            secs = compile_diagram(d, False)
            print(f"compiled engine: compile or load from the cache {secs:.1f} s (before the "
                  "timing)")
        times = []
        res: TuneResult | None = None
        for _ in range(args.repeats):
            t, res = once(args.workers, engine)
            times.append(t)
        assert res is not None
        med = walls[engine] = statistics.median(times)
        print(f"{engine}: wall time {med:.1f} s (median of {len(times)}; goal <= 60 s); "
              f"{res.evaluations} realisations of 30 s -> {res.evaluations / med:.0f} per second; "
              f"Kp = {res.kp:.4f}, Ki = {res.ki:.4f}, E[J] = {res.J_mean:.4f} +- {res.J_std:.4f}")
    if "batch" in walls and "compiled" in walls:
        print(f"speed-up compiled/batch: {walls['batch'] / walls['compiled']:.2f}x (goal >= 3)")


if __name__ == "__main__":
    main()
