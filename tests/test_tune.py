"""The tuner: common random numbers, penalties, reproducibility, the optimisers, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ncs_fsm.analysis.export import read_csv
from ncs_fsm.cli import main
from ncs_fsm.errors import ParameterError
from ncs_fsm.simulate import load, simulate
from ncs_fsm.tune.ga import (
    Generation,
    _record,
    _Tracked,
    fresh_seeds,
    search_seeds,
    tune,
    validation_seed,
)
from ncs_fsm.tune.objective import PENALTY, LaneEvaluator, scenario_from

SHORT = scenario_from(load(), {}, engine="batch", horizon=4.0)
# Reproducibility needs no long runs: past the 1 s dead time, 1 s of response.
SHORTER = scenario_from(load(), {}, engine="batch", horizon=2.0)
BOUNDS = ((0.0, 0.5), (0.0, 0.3))


def make(seeds: list[int]) -> LaneEvaluator:
    return LaneEvaluator(SHORT, seeds)


def test_candidates_share_seeds_and_match_simulate() -> None:
    seeds = search_seeds(3, 4)
    gains = np.array([[0.1563, 0.0939], [0.3, 0.1]])
    j = make(seeds).evaluate(gains)
    assert j.shape == (2, 4)
    sim = simulate(kp=0.3, ki=0.1, runs=4, seed=3, horizon=4.0, engine="interpreted")
    np.testing.assert_array_equal(j[1], sim.J)  # candidate 2 on the same 4 realisations


def test_unstable_candidates_are_penalised_not_a_crash() -> None:
    j = make(search_seeds(0, 2)).evaluate(np.array([[50.0, 40.0], [0.15, 0.09]]))
    assert (j[0] == PENALTY).all()
    assert (j[1] < 100).all()


def test_fresh_seeds_are_disjoint_from_the_search_seeds() -> None:
    assert not set(search_seeds(1, 200)) & set(fresh_seeds(1, 200))


@pytest.mark.parametrize("optimizer", ["ga", "de"])
def test_same_seed_same_answer_and_workers_do_not_matter(optimizer: str) -> None:
    kw = dict(optimizer=optimizer, pop_size=4, generations=2, runs=2, validation_runs=3, seed=5)
    a = tune(lambda s: LaneEvaluator(SHORTER, s), BOUNDS, **kw)  # type: ignore[arg-type]
    b = tune(lambda s: LaneEvaluator(SHORTER, s, workers=2), BOUNDS,
             **kw)  # type: ignore[arg-type]
    assert (a.kp, a.ki, a.J_mean, a.J_in_sample) == (b.kp, b.ki, b.J_mean, b.J_in_sample)
    assert BOUNDS[0][0] <= a.kp <= BOUNDS[0][1] and BOUNDS[1][0] <= a.ki <= BOUNDS[1][1]
    assert a.J_ci95[0] <= a.J_mean <= a.J_ci95[1]
    assert len(a.history) >= 2 and a.history[-1].best <= a.history[0].best
    assert a.evaluations >= 4 * 2 + 3


def test_cli_tune_saves_its_result_history_and_validation_runs(  # type: ignore[no-untyped-def]
        tmp_path, capsys) -> None:
    out = tmp_path / "tune"
    code = main(["tune", "--pop", "4", "--generations", "2", "--runs", "2",
                 "--validation-runs", "3", "--horizon", "2", "--landscape", "2",
                 "--landscape-runs", "1", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    d = json.loads(captured.out)
    for key in ("kp", "ki", "J_mean", "J_ci95", "J_in_sample", "evaluations", "seconds",
                "diverged_candidates", "validation_diverged", "history", "landscape_min"):
        assert key in d
    assert len(d["history"]) == 2 and d["history"][-1]["best_gains"] == [d["kp"], d["ki"]]
    saved = json.loads((out / "tune.json").read_text())
    assert saved == d  # the same result on stdout and in the folder
    assert saved["J_ci95"][0] <= saved["J_mean"] <= saved["J_ci95"][1]
    hist = read_csv(str(out / "history.csv"))
    assert list(hist) == ["generation", "best_J", "mean_J", "best_kp", "best_ki", "evaluated",
                          "diverged"]
    np.testing.assert_array_equal(hist["generation"], [0, 1])
    np.testing.assert_array_equal(hist["best_J"], [g["best"] for g in d["history"]])
    assert (hist["evaluated"] >= 1).all()
    # validation/ holds the validation runs themselves: its mean J is the E[J] printed (the
    # old out/tune held one re-simulated run whose J contradicted E[J])
    runs = read_csv(str(out / "validation" / "runs.csv"))
    assert runs["J"].size == 3
    assert float(np.mean(runs["J"])) == d["J_mean"]
    land = read_csv(str(out / "landscape.csv"))
    assert land["E_J"].size == 4 and float(np.min(land["E_J"])) == d["landscape_min"]
    for name in ("convergence.png", "landscape.png", "validation/step_response.png",
                 "validation/signals.csv", "validation/envelope.csv"):
        assert (out / name).is_file(), name


def test_validation_seed_gives_the_validation_realisations() -> None:
    assert simulate(horizon=1.0, runs=3, seed=validation_seed(7)).seeds == \
        tuple(fresh_seeds(7, 3))


class FakeEvaluator:
    """J = kp + ki on every seed, except: kp > 1 diverges on every seed, kp in (0.8, 1] on the
    first seed only."""

    def __init__(self, seeds: list[int]):
        self.seeds = tuple(seeds)

    def evaluate(self, gains: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(gains)
        j = np.repeat((g[:, 0] + g[:, 1])[:, None], len(self.seeds), axis=1)
        j[g[:, 0] > 1.0] = PENALTY
        j[(g[:, 0] > 0.8) & (g[:, 0] <= 1.0), 0] = PENALTY
        return j


def test_diverging_candidates_are_counted_and_left_out_of_the_mean() -> None:
    tracked = _Tracked(FakeEvaluator([1, 2]), PENALTY)
    gains = np.array([[0.1, 0.1], [0.9, 0.0], [2.0, 0.0], [0.3, 0.1]])
    f = tracked.evaluate(gains).mean(axis=1)
    assert f[1] == (PENALTY + 0.9) / 2 < PENALTY  # one of two runs diverged
    history: list[Generation] = []
    _record(history, gains, f, tracked, None)
    g = history[0]
    assert (g.evaluated, g.diverged) == (4, 2)
    assert g.mean == pytest.approx((0.2 + 0.4) / 2)  # the two candidates with no diverging run
    assert g.best == pytest.approx(0.2) and g.best_gains == (0.1, 0.1)
    assert tracked.total == [4, 2]


def test_tune_reports_diverging_candidates_and_validation_runs() -> None:
    res = tune(lambda s: FakeEvaluator(s), ((0.0, 2.0), (0.0, 0.3)), pop_size=8,
               generations=3, runs=2, validation_runs=5, seed=1)
    assert res.evaluated_candidates == sum(g.evaluated for g in res.history) > 0
    assert res.diverged_candidates == sum(g.diverged for g in res.history) > 0
    assert res.kp <= 0.8 and res.validation_diverged == 0
    bad = tune(lambda s: FakeEvaluator(s), ((1.5, 2.0), (0.0, 0.3)), pop_size=4,
               generations=1, runs=2, validation_runs=5, seed=1)
    assert bad.diverged_candidates == bad.evaluated_candidates
    assert bad.validation_diverged == 5 and bad.J_mean == PENALTY
    assert bad.history[0].mean == float("inf")  # no stable candidate


def test_tune_result_repr_and_summary() -> None:
    res = tune(lambda s: FakeEvaluator(s), BOUNDS, pop_size=4, generations=2, runs=2,
               validation_runs=3, seed=2)
    r = repr(res)
    assert r.startswith("TuneResult(optimizer='ga', kp=") and "generations=2" in r
    assert len(r) < 300
    text = res.summary()
    lines = text.splitlines()
    assert lines[0] == f"GA: Kp = {res.kp:.4f}, Ki = {res.ki:.4f}"
    head = next(i for i, line in enumerate(lines) if line.startswith("generation"))
    assert len(lines) - head - 1 == 2  # one row per generation
    assert res.as_dict()["history"][1]["index"] == 1 and "history" not in \
        res.as_dict(history=False)


def test_cli_tune_diverging_search_is_reported(capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["tune", "--bounds", "3,4,0,0.3", "--pop", "3", "--generations", "1",
                 "--runs", "1", "--validation-runs", "2", "--horizon", "10", "--json"])
    captured = capsys.readouterr()
    assert code == 0
    d = json.loads(captured.out)
    assert d["diverged_candidates"] == d["evaluated_candidates"] > 0
    assert d["validation_diverged"] == 2 and d["history"][0]["diverged"] > 0
    warn = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warn) == 1 and "candidates diverged" in warn[0]


def test_cli_tune_out_is_checked_before_the_search(  # type: ignore[no-untyped-def]
        tmp_path, capsys, monkeypatch) -> None:
    import ncs_fsm.tune.ga as ga

    def no_search(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("the search started before --out was checked")

    monkeypatch.setattr(ga, "tune", no_search)
    afile = tmp_path / "afile"
    afile.write_text("x")
    for bad in (afile, afile / "sub"):
        assert main(["tune", "--out", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: --out {bad}: "), err
    assert afile.read_text() == "x"
    seen = []

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append((tmp_path / "new" / "dir").is_dir())
        raise KeyboardInterrupt  # stop here: only the order matters

    monkeypatch.setattr(ga, "tune", spy)
    assert main(["tune", "--horizon", "2", "--out", str(tmp_path / "new" / "dir")]) == 130
    assert seen == [True]  # the folder existed when the search began


def test_cli_tune_bad_bounds_is_one_line(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["tune", "--bounds", "1,0,0,1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and err[0].startswith("usage: ncs-fsm tune [options]"), err
    assert "--bounds" in err[1]


def test_one_validation_run_prints_no_nan_interval() -> None:
    """With one validation run there is no spread: the summary says so instead of printing
    "+- 0.0000 (95 % CI [nan, nan])"."""
    r = tune(lambda s: LaneEvaluator(SHORTER, s), BOUNDS, optimizer="ga", pop_size=4,
             generations=1, runs=1, validation_runs=1, seed=3)  # type: ignore[arg-type]
    text = r.summary()
    assert "nan" not in text and "no interval from one run" in text
    assert f"E[J] on 1 fresh seeds = {r.J_mean:.4f}" in text


def test_population_is_bounded_by_max_pop(capsys) -> None:  # type: ignore[no-untyped-def]
    """``--pop 100000`` used to crash in pymoo's O(pop^2) duplicate check (74.5 GiB): it is the
    named limit max_pop, one line, exit 2, for ``tune`` and for ``sweep --tune``."""
    from ncs_fsm.tune.ga import MAX_POP, check_settings

    check_settings(BOUNDS, MAX_POP, 1, 200, 1)  # the bounds themselves are allowed
    with pytest.raises(ParameterError, match=r"pop_size x runs: limit max_runs \(1000000\)"):
        check_settings(BOUNDS, MAX_POP, 1, 201, 1)  # one generation: P*M lanes at once
    with pytest.raises(ParameterError, match=rf"pop_size: limit max_pop \({MAX_POP}\)"):
        check_settings(BOUNDS, MAX_POP + 1, 1, 1, 1)
    for argv in (["tune", "--pop", "100000"],
                 ["sweep", "--grid", "p_drop=0,0.1", "--tune", "--tune-pop", "100000",
                  "--no-cache"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "limit max_pop (5000) exceeded" in err[0], err


def test_optimizer_seed_keeps_the_seeds_pymoo_and_scipy_take_and_maps_the_others() -> None:
    from ncs_fsm.tune.ga import optimizer_seed

    assert [optimizer_seed(s) for s in (0, 7, 2 ** 32 - 1)] == [0, 7, 2 ** 32 - 1]
    for s in (-1, -(2 ** 70), 2 ** 32, 2 ** 64):
        assert 0 <= optimizer_seed(s) < 2 ** 32
    assert optimizer_seed(-1) != optimizer_seed(-2)


@pytest.mark.parametrize("optimizer", ["ga", "de"])
@pytest.mark.parametrize("seed", ["-1", str(2 ** 64)])
def test_any_whole_seed_tunes(optimizer: str, seed: str, capsys) -> None:  # type: ignore[no-untyped-def]
    """The audit's ``tune --seed -1`` (and --seed 2**64 with DE): a traceback from numpy."""
    code = main(["tune", "--seed", seed, "--optimizer", optimizer, "--pop", "2",
                 "--generations", "1", "--runs", "1", "--validation-runs", "1", "--horizon",
                 "0.5", "--landscape", "0", "--engine", "batch", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["seed"] == int(seed)
