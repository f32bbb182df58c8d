"""The default engine of a many-run job (``engine="auto"``, ncs_fsm/engine/jit/choice.py): decided
once at the top of the job by the work to do, the compile included. Nothing here compiles: the
decision generates the diagram's source and looks it up in the cache, no more."""

from __future__ import annotations

import pytest

from ncs_fsm.engine.jit import choice
from ncs_fsm.engine.jit.choice import MARGIN, EngineChoice, choose, compile_estimate


def _threshold(charts: int) -> float:
    """The lane-ticks at which the batch estimate is MARGIN times the compile estimate."""
    return MARGIN * compile_estimate(charts) * choice.BATCH_LANE_TICKS_PER_S


def test_cached_code_is_always_compiled() -> None:
    assert choose(True, 1, 6) == EngineChoice("compiled", "auto: its code is cached")


def test_uncached_code_compiles_only_for_enough_work() -> None:
    edge = _threshold(6)
    below, above = choose(False, int(edge * 0.99), 6), choose(False, int(edge * 1.01) + 1, 6)
    assert below.engine == "batch" and "not worth compiling" in below.reason
    assert above.engine == "compiled" and "worth compiling" in above.reason
    assert "compile ~21 s" in above.reason  # 6 chart blocks: 6 + 6 x 2.5 s


def test_workers_share_the_batch_time_but_each_compiles() -> None:
    """Two worker processes halve the batch time; each compiles (or loads) the code itself."""
    work = int(_threshold(6) * 1.5)
    assert choose(False, work, 6).engine == "compiled"
    two = choose(False, work, 6, workers=2)
    assert two.engine == "batch" and "per worker (2)" in two.reason
    assert choice.workers_of(3) == 3 and choice.workers_of(1, dask_workers=4) == 4


def test_more_chart_blocks_need_more_work() -> None:
    work = int(_threshold(2) * 1.5)
    assert choose(False, work, 2).engine == "compiled"
    assert choose(False, work, 12).engine == "batch"
    assert compile_estimate(12) > compile_estimate(2) > 0


def test_without_numba_the_batch_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    import ncs_fsm.engine.jit as jit
    from ncs_fsm.diagram.build import build
    from ncs_fsm.simulate import load

    monkeypatch.setattr(jit, "available", lambda: False)
    d = build(load(), {}, engine="auto")
    assert choice.choose_for(d, 10 ** 12) == EngineChoice("batch", "auto: numba is not "
                                                          "installed")


def _tiny_cache(monkeypatch: pytest.MonkeyPatch, tmp_path: object) -> None:
    """An empty cache of generated code: nothing is cached, so the work decides."""
    from ncs_fsm.engine.jit import cache

    monkeypatch.setattr(cache, "_DIR", tmp_path)
    monkeypatch.setattr(cache, "_READY", set())


def test_tune_default_engine_on_a_large_job_is_compiled(monkeypatch: pytest.MonkeyPatch,
                                                         tmp_path: object) -> None:
    """tune's documented run (pop 24, 15 generations, 16 seeds, 400 validation runs) on the
    paper loop, uncached, resolves to the compiled engine, and a tiny one to the batch engine:
    the engine the evaluators get (a stand-in search records it; nothing runs)."""
    pytest.importorskip("numba")
    import ncs_fsm.tune.ga as ga
    from ncs_fsm.simulate import load
    from ncs_fsm.tune.objective import scenario_from

    _tiny_cache(monkeypatch, tmp_path)
    seen: list[str] = []

    def fake(make, *args):  # type: ignore[no-untyped-def]
        seen.append(make([1]).scenario.engine)
        return ga.TuneResult(0.1, 0.1, 1.0, 1.0, 0.0, (1.0, 1.0), 1, 1, 0.0, (), "ga", {})

    monkeypatch.setattr(ga, "_tune", fake)
    big = ga.tune(scenario_from(load(), {}), ((0, 0.5), (0, 0.3)))
    small = ga.tune(scenario_from(load(), {}, horizon=0.5), ((0, 0.5), (0, 0.3)), pop_size=2,
                    generations=1, runs=2, validation_runs=2)
    assert seen == ["compiled", "batch"]
    assert big.settings["engine"] == "compiled"
    assert "worth compiling" in str(big.settings["engine_reason"])
    assert small.settings["engine"] == "batch"
    forced = ga.tune(scenario_from(load(), {}, engine="batch"), ((0, 0.5), (0, 0.3)))
    assert seen[-1] == "batch" and forced.settings["engine_reason"] == ""


def test_simulate_reports_the_engine_and_why(monkeypatch: pytest.MonkeyPatch,
                                             tmp_path: object) -> None:
    """A short default simulation, uncached, runs on the batch engine and says why."""
    pytest.importorskip("numba")
    from ncs_fsm.simulate import simulate

    _tiny_cache(monkeypatch, tmp_path)
    res = simulate(runs=2, horizon=0.5)
    assert res.scenario["engine"] == "batch"
    assert res.engine_reason.startswith("auto: batch ~") and "not worth" in res.engine_reason
    assert simulate(runs=2, horizon=0.5, engine="batch").engine_reason == ""


def test_cli_json_says_why(monkeypatch: pytest.MonkeyPatch, tmp_path: object,
                           capsys: pytest.CaptureFixture[str]) -> None:
    """``simulate --json`` and ``sweep --json`` carry the reason beside the engine."""
    pytest.importorskip("numba")
    import json

    from ncs_fsm.cli import main

    _tiny_cache(monkeypatch, tmp_path)
    assert main(["simulate", "--runs", "2", "--horizon", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "batch" and "not worth compiling" in out["engine_reason"]
    assert main(["sweep", "--grid", "p_drop=0,0.1", "--runs", "2", "--horizon", "0.5",
                 "--no-cache", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "batch" and "not worth compiling" in out["engine_reason"]


def test_sweep_decides_on_the_code_of_most_of_its_work(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: object) -> None:
    """A sweep at given gains decides on its chunks' code (link probes, y logged); under
    ``--tune`` most of the work is the search, so it decides on the evaluations' code (no
    probes, nothing logged), as ``tune`` does."""
    pytest.importorskip("numba")
    import ncs_fsm.sweep.run as sweep_run
    from ncs_fsm.sweep import Axis
    from ncs_fsm.sweep.tune_point import TuneSettings

    seen: list[tuple[bool, tuple[str, ...]]] = []
    real = sweep_run.decide_engine

    def spy(engine, d, lane_ticks, probes=True, full=(), workers=1):  # type: ignore[no-untyped-def]
        seen.append((probes, tuple(full)))
        return real(engine, d, lane_ticks, probes, full, workers)

    _tiny_cache(monkeypatch, tmp_path)
    monkeypatch.setattr(sweep_run, "decide_engine", spy)
    axes = (Axis("p_drop", (0.0,)),)
    sweep_run.sweep(None, axes, runs=2, horizon=0.3)
    sweep_run.sweep(None, axes, runs=2, horizon=0.3,
                    tune=TuneSettings(pop_size=4, generations=1, runs=2, seed=1))
    assert seen[0][0] is True and "y" in seen[0][1]
    assert seen[1] == (False, ())


def _builds(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The engine of every diagram built from a DiagramBuild (simulate's, tune's), in order."""
    from ncs_fsm.simulate_parts import DiagramBuild

    engines: list[str] = []
    real = DiagramBuild.build

    def counting(self):  # type: ignore[no-untyped-def]
        engines.append(self.engine)
        return real(self)

    monkeypatch.setattr(DiagramBuild, "build", counting)
    return engines


def test_simulate_decides_on_the_diagram_it_built(monkeypatch: pytest.MonkeyPatch,
                                                  tmp_path: object) -> None:
    """Deciding the engine does not build the diagram again: a default simulation in this
    process builds once (on 'auto') and runs that diagram on the engine decided, its chart
    blocks included."""
    pytest.importorskip("numba")
    from ncs_fsm.simulate import simulate

    _tiny_cache(monkeypatch, tmp_path)
    engines = _builds(monkeypatch)
    res = simulate(runs=2, horizon=0.5)
    assert engines == ["auto"]
    assert res.scenario["engine"] == res.diagram.engine == "batch"
    assert {b.engine for b in res.diagram.charts.values()} == {"batch"}


def test_cli_tune_decides_on_the_diagram_it_checked(monkeypatch: pytest.MonkeyPatch,
                                                    tmp_path: object,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """``ncs-fsm tune`` decides the engine on the diagram it built to check its input: one
    build on 'auto', the evaluators' on the engine decided (a small search: the batch engine)."""
    pytest.importorskip("numba")
    import json

    from ncs_fsm.cli import main

    _tiny_cache(monkeypatch, tmp_path)
    engines = _builds(monkeypatch)
    assert main(["tune", "--pop", "2", "--generations", "1", "--runs", "2",
                 "--validation-runs", "2", "--horizon", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert engines[0] == "auto" and set(engines[1:]) == {"batch"}, engines
    assert out["engine"] == "batch" and "not worth compiling" in out["engine_reason"]
