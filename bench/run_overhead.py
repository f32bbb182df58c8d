"""CPU seconds of the compiled engine's repeated runs on a diagram a worker keeps: a sweep
chunk (``run_part`` of 200 runs of the paper loop, as ``run_chunk`` runs it) and ``tune``'s
documented search on the paper loop (pop 24, 15 generations, 16 seeds, 400 validation runs).

    python bench/run_overhead.py [ROUNDS]

prints one line per round: ``part <cpu s> tune <cpu s>`` (the part: median of 5 calls).
The diagram's compiled code must be in the cache (run it once with --engine compiled).
Compare two checkouts by running this alternately with each one's ``PYTHONPATH``.
"""

from __future__ import annotations

import statistics
import sys
import time

from ncs_fsm.diagram.build import Diagram
from ncs_fsm.engine.random import derive_seeds
from ncs_fsm.simulate import CHUNK, load, run_plan
from ncs_fsm.simulate_parts import DiagramBuild, SimPart, run_part
from ncs_fsm.sweep.run import CHUNK_LOGS
from ncs_fsm.tune.ga import tune
from ncs_fsm.tune.objective import scenario_from


def chunk_job(runs: int = 200) -> tuple[SimPart, Diagram]:
    """A sweep chunk of ``runs`` runs of the paper loop on the compiled engine, as
    ``run_chunk`` makes it, and its diagram (built once, kept as a worker keeps it)."""
    target = DiagramBuild(load(), (), True, "compiled")
    d = target.build()[0]
    full, chunk = run_plan(d, runs, 0, CHUNK, CHUNK_LOGS)
    return SimPart(target, 1e6, full, tuple(derive_seeds(1, runs)), 0, 0, chunk, runs,
                   envelopes=False), d


def main(rounds: int) -> None:
    job, d = chunk_job()
    run_part(job, d)  # loads the code
    scenario = scenario_from(job.target.spec, {}, engine="compiled")
    for _ in range(rounds):
        parts = []
        for _ in range(5):
            t0 = time.process_time()
            run_part(job, d)
            parts.append(time.process_time() - t0)
        t0 = time.process_time()
        tune(scenario, ((0.0, 0.5), (0.0, 0.3)))
        print(f"part {statistics.median(parts):.4f} tune {time.process_time() - t0:.3f}",
              flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
