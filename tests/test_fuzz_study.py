"""Fuzzing the study file loader (``ncs-fsm sweep --study``): mutated copies of the example study
files, with the mutations of tests/test_fuzz_loaders.py (deleted, swapped and doubled lines, key
typos, values of another type, unicode, control and non-UTF-8 bytes, deep nesting, aliases and
alias bombs, tags, huge and non-finite numbers, broken indentation, truncation, flipped bytes).

Each case goes through :func:`ncs_fsm.sweep.study.load_study` and, one in
:data:`PLAN_EVERY`, through the command line's merge of the file with its options
(:func:`ncs_fsm.cli.sweep_plan.plan`, which also swaps the file's links into the diagram). Only
two outcomes are allowed: success, or the project's own error, each diagnostic one printable
line. The cases run in a child process (this file run as a script) with the memory and CPU bounds
of the loaders' fuzz test; case ``i`` is made from ``random.Random(SEED + i)``
(``python tests/test_fuzz_study.py --child 0 N --only I`` reproduces one).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_fuzz_loaders import MEMORY_MARGIN, mutate, run_one  # noqa: E402

SEED = 41_016
CASES = 600  # about 3 s of CPU
PLAN_EVERY = 10
EXAMPLES = sorted((ROOT / "docs" / "examples").glob("*.yaml"))


def _target(path: str, plan_it: bool) -> None:
    from ncs_fsm.sweep.study import load_study

    load_study(path)
    if plan_it:
        from ncs_fsm.cli import build_parser
        from ncs_fsm.cli.sweep_plan import plan

        plan(build_parser().parse_args(["sweep", "--study", path]))


def run_cases(first: int, count: int, only: int | None = None) -> dict[str, Any]:
    import resource

    import ncs_fsm.cli.sweep_plan  # noqa: F401 - imported before the memory limit is set
    import ncs_fsm.diagram.build  # noqa: F401
    import ncs_fsm.sweep.study  # noqa: F401

    seeds = [p.read_bytes() for p in EXAMPLES]
    with open("/proc/self/statm") as fh:
        vm = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    resource.setrlimit(resource.RLIMIT_AS, (vm + MEMORY_MARGIN,
                                            resource.getrlimit(resource.RLIMIT_AS)[1]))
    stats = {"cases": 0, "ok": 0, "errors": 0, "failures": 0}
    work = Path(tempfile.mkdtemp(prefix="ncs_fuzz_study_"))
    for i in ([only] if only is not None else range(first, first + count)):
        r = random.Random(SEED + i)
        data, how = mutate(r, r.choice(seeds))
        path = work / f"case{i}.yaml"
        path.write_bytes(data)
        print(json.dumps({"start": i}), flush=True)
        outcome: list[str] = []

        def case(path: Path = path, plan_it: bool = i % PLAN_EVERY == 0,
                 outcome: list[str] = outcome) -> None:
            try:
                _target(str(path), plan_it)
                outcome.append("ok")
            except Exception:
                outcome.append("error")
                raise
        problem = run_one(case)
        stats["cases"] += 1
        if problem is None:
            stats["ok" if outcome == ["ok"] else "errors"] += 1
        else:
            stats["failures"] += 1
            print(json.dumps({"case": i, "mutations": how, "problem": problem[:2000]}),
                  flush=True)
        path.unlink()
    work.rmdir()
    return stats


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "--child":
    sys.path.insert(0, str(ROOT))
    a = sys.argv[2:]
    print(json.dumps({"stats": run_cases(int(a[0]), int(a[1]),
                                         int(a[3]) if len(a) > 3 and a[2] == "--only"
                                         else None)}), flush=True)


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc/self/statm")
def test_mutated_study_files_give_only_our_errors() -> None:
    assert EXAMPLES
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, "--child", "0", str(CASES)],
                          capture_output=True, text=True, timeout=180, cwd=str(ROOT),
                          env=dict(os.environ, PYTHONHASHSEED="0"))
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    stats = next((r["stats"] for r in records if "stats" in r), None)
    if stats is None:
        started_cases = [r["start"] for r in records if "start" in r]
        raise AssertionError(f"the fuzz child stopped (exit {proc.returncode}) in case "
                             f"{started_cases[-1] if started_cases else None}: "
                             f"{proc.stderr[-2000:]} ({time.perf_counter() - started:.0f} s)")
    failures = [r for r in records if "case" in r]
    assert failures == [], "\n".join(json.dumps(f) for f in failures[:20])
    assert stats["cases"] == CASES
    assert stats["ok"] > CASES // 20 and stats["errors"] > CASES // 4, stats
