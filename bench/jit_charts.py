"""Many more charts against the compiled engine than the test suite compiles (by hand).

Runs tests/test_engine_jit_charts.py with every conformance chart of the events, junctions,
super step and change files (``NCS_FSM_JIT_CONFORMANCE=all``) and ``--examples`` hypothesis examples
per generator family of at most ``--max-states`` states, then prints the number of charts
compiled and compared and the CPU time. Each chart is one numba compile (a few seconds of CPU
for a small chart); the machine code is cached, so a second run is quicker::

    python bench/jit_charts.py --examples 20 --max-states 8
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import pytest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=20, help="hypothesis examples per family")
    ap.add_argument("--max-states", type=int, default=8, help="largest generated chart")
    ap.add_argument("-k", default="", help="pytest -k expression (default: every test)")
    args = ap.parse_args()
    os.environ["NCS_FSM_JIT_CONFORMANCE"] = "all"
    os.environ["NCS_FSM_JIT_EXAMPLES"] = str(args.examples)
    os.environ["NCS_FSM_JIT_MAX_STATES"] = str(args.max_states)
    root = Path(__file__).resolve().parent.parent
    sys.path.insert(0, str(root / "tests"))
    import jit_chart_helpers

    t0, w0 = time.process_time(), time.perf_counter()
    argv = ["-q", "-x", "-p", "no:cacheprovider", str(root / "tests" / "test_engine_jit_charts.py")]
    if args.k:
        argv += ["-k", args.k]
    code = pytest.main(argv)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - t0 + children.ru_utime + children.ru_stime
    print(f"charts compared with compiled code: {jit_chart_helpers.COMPARED[0]}; "
          f"CPU {cpu:.0f} s, wall {time.perf_counter() - w0:.0f} s; pytest exit {int(code)}")
    return int(code)


if __name__ == "__main__":
    raise SystemExit(main())
