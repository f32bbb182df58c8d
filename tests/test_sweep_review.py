"""Review of issue #16 (sweep and execution layer): tests that fail when a piece of the sweep
is dropped or changed (the cache key's version and chart contents, the ``unstable`` rule,
chunking and the reassembly of chunks in seed order, the count of a
tuned point's realisations, the backend options checked before the grid, resuming after an
interrupted sweep, the lost packets of a point summed over its chunks). Small: the batch engine,
2 s horizons, 4 runs."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ncs_fsm.sweep.run as sweep_run
from ncs_fsm.analysis.execution import Executor
from ncs_fsm.cli import main
from ncs_fsm.errors import ParameterError
from ncs_fsm.sweep import parse_axis, sweep
from ncs_fsm.sweep.run import ChunkResult, point_row

ROOT = Path(__file__).resolve().parent.parent
H = 2.0  # (at 1 s every run of the paper loop has the same J: its order would not show)
AX = (parse_axis("p_drop=0,0.2,0.4"),)
KW: dict[str, Any] = dict(runs=4, seed=3, horizon=H, engine="batch")


# ------------------------------------------------------------------ the cache key


def test_cache_key_holds_the_version(tmp_path, monkeypatch):
    kw = {**KW, "cache_dir": str(tmp_path)}
    assert sweep(None, AX[:1], **kw).computed == 3
    assert sweep(None, AX[:1], **kw).cached == 3
    monkeypatch.setattr(sweep_run, "__version__", "0.0.0-other")
    assert sweep(None, AX[:1], **kw).computed == 3  # another version computes again


def test_cache_key_holds_the_code(tmp_path, monkeypatch):
    """Other ncs_fsm source code (an engine edited, the version unchanged) computes again."""
    kw = {**KW, "cache_dir": str(tmp_path)}
    assert sweep(None, AX[:1], **kw).computed == 3
    monkeypatch.setattr(sweep_run, "code_digest", lambda: "other code")
    assert sweep(None, AX[:1], **kw).computed == 3


def test_code_digest_is_the_package_sources(tmp_path, monkeypatch):
    """code_digest() changes with any byte of a source file of the package."""
    import ncs_fsm.sweep.cache as cache

    pkg = tmp_path / "ncs_fsm"
    (pkg / "sweep").mkdir(parents=True)
    (pkg / "engine.py").write_text("X = 1\n")
    monkeypatch.setattr(cache, "__file__", str(pkg / "sweep" / "cache.py"))
    cache.code_digest.cache_clear()
    try:
        first = cache.code_digest()
        (pkg / "engine.py").write_text("X = 2\n")
        cache.code_digest.cache_clear()
        assert cache.code_digest() != first
    finally:
        cache.code_digest.cache_clear()


def test_cache_key_holds_the_charts_content(tmp_path):
    """A chart file edited under an unchanged diagram file is another content."""
    charts = tmp_path / "charts"
    shutil.copytree(ROOT / "charts", charts)
    kw = {**KW, "cache_dir": str(tmp_path / "cache")}
    diagram = str(charts / "paper_loop.yaml")
    assert sweep(diagram, AX[:1], **kw).computed == 3
    assert sweep(diagram, AX[:1], **kw).cached == 3
    chart = charts / "packet_drop.yaml"
    text = chart.read_text()
    assert "min: 0, max: 1, description: drop probability" in text
    chart.write_text(text.replace("description: drop probability", "description: drops"))
    assert sweep(diagram, AX[:1], **kw).computed == 3


# ------------------------------------------------------------------ rows


def _part(diverged: list[bool]) -> ChunkResult:
    j = np.array([np.inf if d else 1.0 + i for i, d in enumerate(diverged)])
    return ChunkResult({"J": j}, np.array(diverged), {}, {}, (0.1, 0.2), "batch")


def test_one_diverging_run_makes_the_point_unstable():
    """Any run diverged -> unstable (a point where exactly one of several runs diverges)."""
    row = point_row({"kp": 1.0}, [_part([False, False]), _part([True, False])], 1e6)
    assert row["unstable"] is True and row["diverged"] == 1 and row["runs"] == 4
    assert row["diverged_fraction"] == 0.25
    assert point_row({}, [_part([False, False, False])], 1e6)["unstable"] is False


def test_the_divergence_bound_reaches_the_chunks():
    """A chunk's divergence test uses the sweep's bound, not the default (under which no run
    here diverges, test_sweep.py): below every run's J, every run of every point diverged (cut
    into chunks of 3)."""
    res = sweep(None, AX, **KW, chunk=3, divergence_bound=1e-3)
    assert [(r["diverged"], r["unstable"]) for r in res.rows] == [(4, True)] * 3


def test_the_engine_reported_is_the_one_that_ran():
    """Under the engine 'auto' the sweep reports what its chunks ran, not 'auto': decided once
    for the whole sweep (ncs_fsm/engine/jit/choice.py), the compiled engine when the diagram's
    code is in the cache (loaded), else for a job this small the batch engine (two runs of 1 s
    are far from paying for a compile: nothing compiles here), the same for every chunk."""
    pytest.importorskip("numba")
    res = sweep(None, (parse_axis("p_drop=0.1"),), runs=2, seed=1, horizon=1.0, engine="auto",
                chunk=1)
    cached = res.engine_reason == "auto: its code is cached"
    assert res.engine == ("compiled" if cached else "batch"), (res.engine, res.engine_reason)
    assert cached or "not worth compiling" in res.engine_reason, res.engine_reason


# ------------------------------------------------------------------ execution layer


class _Reversed(Executor):
    """Runs every job here and hands the results over last first (any order is allowed)."""

    workers = 2

    def __init__(self) -> None:
        self.jobs = 0

    def run(self, fn, jobs, done):  # type: ignore[no-untyped-def]
        self.jobs += len(jobs)
        results = [fn(j) for j in jobs]
        for i in reversed(range(len(jobs))):
            done(i, results[i])


def test_chunks_are_jobs_put_back_in_seed_order(monkeypatch):
    """``chunk`` cuts each point into ceil(runs / chunk) jobs; a point's per-run figures are
    put back in seed order whatever the order of completion."""
    seen: list[np.ndarray] = []
    real = sweep_run.point_row

    def spy(point, parts, bound):  # type: ignore[no-untyped-def]
        seen.append(np.concatenate([p.per_run["J"] for p in parts]))
        return real(point, parts, bound)

    monkeypatch.setattr(sweep_run, "point_row", spy)
    whole = sweep(None, AX, **KW)
    ref = list(seen)
    seen.clear()
    rev = _Reversed()
    cut = sweep(None, AX, **KW, chunk=3, executor=rev)
    assert rev.jobs == 3 * 2  # 3 points x ceil(4 / 3) jobs
    assert len(seen) == 3  # the points finished last first
    assert len(set(ref[1].tolist())) == 4  # the runs differ: their order shows
    for a, b in zip(ref, seen[::-1], strict=True):
        assert np.array_equal(a, b)
    assert cut.rows == whole.rows


def test_backend_options_are_checked_before_the_grid_builds(monkeypatch, capsys):
    """A bad backend option is reported before any grid value is built (or simulated), by the
    API and by the command."""
    built = []
    real = sweep_run.build
    monkeypatch.setattr(sweep_run, "build", lambda *a, **k: built.append(1) or real(*a, **k))
    with pytest.raises(ParameterError, match="--workers"):
        sweep(None, AX, **KW, workers=0)
    with pytest.raises(ParameterError, match="exclude each other"):
        sweep(None, AX, **KW, workers=2, dask_workers=2)
    assert main(["sweep", "--grid", "p_drop=0,0.1", "--workers", "2", "--dask-workers", "2",
                 "--no-cache"]) == 2
    assert "exclude each other" in capsys.readouterr().err
    assert built == []


# ------------------------------------------------------------------ resume


def test_an_interrupted_sweep_resumes_with_the_points_left(tmp_path, monkeypatch):
    """Each finished point is cached when it finishes: a sweep stopped after two points
    computes only the others when run again, and gives the uninterrupted rows."""
    kw = {**KW, "cache_dir": str(tmp_path)}
    full = sweep(None, AX, **{**KW, "cache_dir": None})
    real = sweep_run.point_row
    calls = []

    def stop_after_two(point, parts, bound):  # type: ignore[no-untyped-def]
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(point)
        return real(point, parts, bound)

    monkeypatch.setattr(sweep_run, "point_row", stop_after_two)
    with pytest.raises(KeyboardInterrupt):
        sweep(None, AX, **kw)
    monkeypatch.setattr(sweep_run, "point_row", real)
    again = sweep(None, AX, **kw)
    assert (again.computed, again.cached) == (1, 2)
    assert again.rows == full.rows


def test_cli_chunk_cuts_the_jobs(monkeypatch, capsys):
    """``ncs-fsm sweep --chunk`` reaches the sweep: 2 points x ceil(4 / 3) jobs."""
    counts = []
    real = sweep_run.run_jobs

    def spy(fn, jobs, done, **kw):  # type: ignore[no-untyped-def]
        counts.append(len(jobs))
        return real(fn, jobs, done, **kw)

    monkeypatch.setattr(sweep_run, "run_jobs", spy)
    assert main(["sweep", "--grid", "p_drop=0,0.1", "--runs", "4", "--chunk", "3",
                 "--horizon", "1", "--engine", "batch", "--no-cache", "--json"]) == 0
    assert counts == [4]
    assert main(["sweep", "--grid", "p_drop=0,0.1", "--runs", "4", "--horizon", "1",
                 "--engine", "batch", "--no-cache", "--json"]) == 0
    assert counts == [4, 2]
    capsys.readouterr()


def test_lost_packets_and_their_warnings_per_point(capsys):
    """A point whose delay bound overfills the delay queues (simulate's own case,
    test_simulate.py) reports the packets lost, summed over its chunks, as simulate counts
    them, and warns about them on stderr, prefixed by the point; the point without delay loses
    none."""
    import json

    from ncs_fsm.simulate import simulate

    assert main(["sweep", "--grid", "delay_max=0,4", "--runs", "2", "--seed", "2", "--horizon",
                 "6", "--engine", "batch", "--chunk", "1", "--no-cache", "--json"]) == 0
    cap = capsys.readouterr()
    calm, lossy = json.loads(cap.out)["points"]
    assert calm["lost_packets"] == {} and calm["warnings"] == []
    ref = simulate(runs=2, seed=2, horizon=6.0, engine="batch", delay_max=4.0)
    assert lossy["lost_packets"] == {k: v for k, v in sorted(ref.overflow.items()) if v}
    assert lossy["lost_packets"]["sc.random_delay"] > 0
    assert any("queue_size" in w for w in lossy["warnings"])
    assert "ncs-fsm sweep: warning: delay_max=4: " in cap.err and "queue_size" in cap.err
