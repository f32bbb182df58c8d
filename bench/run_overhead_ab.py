"""In one process, interleaved: a 200-run sweep chunk (``run_part`` on a kept paper-loop
diagram, compiled engine) with the per-run memos of the compiled engine cleared before the
call (what every call did before they existed: loading the lane function's module and
calling it once, the streams' keys) against the same call with them kept, in alternating
order. Prints the CPU seconds of both and the median of the per-round ratios.

    python bench/run_overhead_ab.py [ROUNDS]
"""

from __future__ import annotations

import statistics
import sys
import time

from run_overhead import chunk_job

from ncs_fsm.engine.jit import run as jit_run
from ncs_fsm.engine.random import stream_key
from ncs_fsm.simulate_parts import run_part


def main(rounds: int) -> None:
    job, d = chunk_job()
    run_part(job, d)
    cold, warm = [], []
    def timed(clear: bool) -> float:
        if clear:
            jit_run._PREPARED.clear()
            stream_key.cache_clear()
        t0 = time.process_time()
        run_part(job, d)
        return time.process_time() - t0

    for i in range(rounds):  # the order alternates from round to round
        if i % 2:
            warm.append(timed(False))
            cold.append(timed(True))
        else:
            cold.append(timed(True))
            warm.append(timed(False))
    ratios = [w / c for w, c in zip(warm, cold, strict=True)]
    print(f"cleared {statistics.median(cold):.4f} s, kept {statistics.median(warm):.4f} s, "
          f"median ratio kept/cleared {statistics.median(ratios):.3f} ({rounds} rounds)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 15)
