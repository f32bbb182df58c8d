"""The compiled engine from a read-only installation (issue #14: later runs load the cached
machine code "also from a wheel in a read-only site-packages").

The package is copied into a fresh directory made read-only (``chmod -R a-w``) and put first on
``PYTHONPATH``; two processes in turn run a compiled simulation of a one-chart diagram with a
fresh ``NCS_FSM_CACHE_DIR``. Nothing may be written into the package directory (the generated
module, numba's cache of it and of the helpers all live in the cache directory), the first
process compiles (numba's dispatchers count a miss for the lane function, and for the chart's
tick where it is a module of its own, ``NCS_FSM_JIT_CHARTS=module``) and the second loads (a hit,
no miss). Root ignores file modes, so
as root each process runs in a mount namespace of its own (``unshare -m``) where the copy is
bind-mounted read-only onto itself: a read-only file system, as a system's site-packages can
be (the test is skipped, saying why, where that is not possible).

It compiles the helpers of the generated code once more (numba keys its cache by the source
file's path) and a lane function of one small chart: about 11 s of CPU, both processes.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parent.parent

CHART = """\
chart: g
sample_time: 0.1
data:
  u: {scope: input, type: double}
  y: {scope: output, type: double, initial: 0.0}
default: {to: A}
states:
  A:
    during: y = 0.5 * y + u + uniform(0.0, 1.0)
"""
DIAGRAM = """\
diagram: d
horizon: 2.0
blocks:
  ref: {type: step, time: 0.0, initial: 0.0, final: 1.0}
  g:   {type: chart, file: g.yaml}
wires:
  - ref.out -> g.u
log:
  y: g.y
"""
SCRIPT = """\
import json, sys
import ncs_fsm
from ncs_fsm.simulate import simulate
from ncs_fsm.engine.jit import cache
from ncs_fsm.engine.jit.run import STATS
res = simulate(sys.argv[1], runs=3, seed=1, engine="compiled")
stats = [getattr(m, f).stats for m in cache._LOADED.values() for f in ("run_lanes", "tick")
         if hasattr(m, f)]  # the lane function and the chart's tick
print(json.dumps({"file": ncs_fsm.__file__, "engine": res.scenario["engine"], "n": len(stats),
                  "hits": sum(sum(st.cache_hits.values()) for st in stats),
                  "misses": sum(sum(st.cache_misses.values()) for st in stats),
                  "load_s": STATS.compile_s, "y": res.signals["y"].tolist()}))
"""


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*")}


@pytest.fixture
def place() -> Iterator[Path]:
    """A directory every user can read (pytest's tmp_path is private to its owner)."""
    d = Path(tempfile.mkdtemp(prefix="ncs_fsm_ro_"))
    d.chmod(0o755)
    try:
        yield d
    finally:
        for p in [d, *d.rglob("*")]:
            if not p.is_symlink():
                p.chmod(p.stat().st_mode | stat.S_IWUSR)
        shutil.rmtree(d, ignore_errors=True)


def test_a_read_only_package_runs_compiled_and_loads_its_cache(place: Path) -> None:
    site, work, cache_dir = place / "site", place / "work", place / "cache"
    prefix: list[str] = []
    if os.geteuid() == 0:  # root writes through any file mode: a read-only mount instead
        prefix = ["unshare", "-m", "sh", "-c", 'mount --bind -o ro "$0" "$0" && exec "$@"',
                  str(site)]
        site.mkdir()
        probe = subprocess.run([*prefix, "sh", "-c", f"touch {site}/x"], capture_output=True,
                               text=True, check=False)
        if probe.returncode == 0 or "Read-only" not in probe.stderr:
            pytest.skip("running as root (file modes do not stop root) and no read-only bind "
                        f"mount in a mount namespace here (unshare -m): {probe.stderr[-200:]}")
        site.rmdir()
    shutil.copytree(ROOT / "ncs_fsm", site / "ncs_fsm",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    work.mkdir()
    (work / "g.yaml").write_text(CHART)
    (work / "d.yaml").write_text(DIAGRAM)
    cache_dir.mkdir()
    for p in [site, *site.rglob("*")]:
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    before = _tree(site)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "NCS_FSM_"))}
    env.update(PYTHONPATH=str(site), NCS_FSM_CACHE_DIR=str(cache_dir), HOME=str(work),
               PYTHONDONTWRITEBYTECODE="")

    def one() -> dict:
        proc = subprocess.run([*prefix, sys.executable, "-c", SCRIPT, str(work / "d.yaml")],
                              env=env, cwd=work, capture_output=True, text=True, check=False,
                              timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out: dict = json.loads(proc.stdout.strip().splitlines()[-1])
        return out

    first = one()
    assert first["file"].startswith(str(site)), first["file"]
    assert first["engine"] == "compiled"
    assert first["n"] >= 1 and first["misses"] >= first["n"] and first["hits"] == 0, first
    second = one()
    # loaded, not compiled: the lane function's machine code (it holds the chart's tick, which
    # is then not dispatched at all)
    assert second["hits"] >= 1 and second["misses"] == 0
    assert second["y"] == first["y"]
    assert second["load_s"] < first["load_s"]
    assert _tree(site) == before  # nothing written into the package
    assert any(cache_dir.rglob("*.nbi")) and any(cache_dir.glob("ncs_fsm_jit_*.py"))
