"""Where the batch engine's time goes: wall time of every block of the paper loop, one run.

Wraps each block's ``output`` and ``update`` with a timer (the wrapping adds a few per cent),
runs ``schedule.run(diagram, seeds, keep=0)`` once after a one-lane warm-up, and prints the
blocks by time spent, with the run's total and mean J.

    python bench/blocks.py                    # 1000 lanes
    python bench/blocks.py --lanes 10000
    python bench/blocks.py --set sc.random_delay.queue_size=64 --set ca.random_delay.queue_size=64
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ncs_fsm.diagram.build import build  # noqa: E402
from ncs_fsm.diagram.schedule import run  # noqa: E402
from ncs_fsm.engine.random import derive_seeds  # noqa: E402
from ncs_fsm.simulate import load  # noqa: E402


def _timed(f: Callable[[int, list[Any]], None], name: str,
           acc: collections.defaultdict[str, float]) -> Callable[[int, list[Any]], None]:
    def g(k: int, sig: list[Any]) -> None:
        t0 = time.perf_counter()
        f(k, sig)
        acc[name] += time.perf_counter() - t0
    return g


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lanes", type=int, default=1000)
    ap.add_argument("--horizon", type=float, default=30.0)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=INT",
                    help="an integer block parameter, e.g. sc.random_delay.queue_size=16")
    a = ap.parse_args(argv)
    sets = {k: int(v) for k, v in (s.split("=", 1) for s in a.set)}
    d = build(load(), sets, engine="batch", horizon=a.horizon)
    run(d, derive_seeds(1, 1), keep=0)  # warm-up
    acc: collections.defaultdict[str, float] = collections.defaultdict(float)
    for b in d.blocks:
        for meth in ("output", "update"):
            name = f"{getattr(b, 'name', type(b).__name__)} ({type(b).__name__}.{meth})"
            setattr(b, meth, _timed(getattr(b, meth), name, acc))
    t0 = time.perf_counter()
    raw = run(d, derive_seeds(0, a.lanes), keep=0)
    total = time.perf_counter() - t0
    assert raw.cost is not None
    print(f"{a.lanes} lanes, {a.horizon:g} s: {total:.3f} s in all, mean J "
          f"{float(raw.cost.J.mean()):.9f}")
    for name, s in sorted(acc.items(), key=lambda kv: -kv[1]):
        if s >= 0.001:
            print(f"{s * 1e3:9.1f} ms  {100 * s / total:5.1f} %  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
