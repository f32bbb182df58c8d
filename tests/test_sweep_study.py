"""``ncs-fsm sweep --tune`` (the gains tuned at every point) and study files (``--study``): a tuned
point is exactly ``ncs-fsm tune`` at that point's settings, tuned points are cached with the
tuner's settings in the key, the study loader's errors are one located line each (every kind),
its JSON Schema agrees with it, and a study file gives the same output as the equivalent
``--grid`` command. Small: tiny GAs (population 4, 2 generations, 2 search seeds), 1-2 s
horizons, the batch engine."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema
import pytest
from execution_helpers import Elsewhere, drop_everything, paper_copy

from ncs_fsm.cli import main
from ncs_fsm.engine.random import derive_seeds
from ncs_fsm.errors import LoadError, ParameterError
from ncs_fsm.simulate import simulate
from ncs_fsm.sweep import parse_axis, sweep
from ncs_fsm.sweep.run import MAX_SWEEP_REALISATIONS
from ncs_fsm.sweep.study import MAX_STUDY_AXES, json_schema, load_study
from ncs_fsm.sweep.tune_point import TuneSettings
from ncs_fsm.tune.ga import search_seeds

ROOT = Path(__file__).resolve().parent.parent
H = 2.0
TINY = TuneSettings(pop_size=4, generations=2, runs=2, seed=1)
TINY_ARGS = ["--tune", "--tune-pop", "4", "--tune-generations", "2", "--tune-runs", "2"]


@pytest.fixture(scope="module")
def tuned():
    return sweep(None, (parse_axis("p_drop=0,0.3"),), runs=3, horizon=H, engine="batch",
                 tune=TINY)


def test_tuned_point_is_tune_at_that_point(tuned, capsys):
    """The point's gains are what ``ncs-fsm tune`` finds with the same settings and the point's
    parameter as --set (the same search seeds and GA seed at every point); its E[J] is
    ``simulate`` at those gains with the sweep's runs."""
    row = tuned.rows[1]
    assert row["p_drop"] == 0.3
    rc = main(["tune", "--set", "p_drop=0.3", "--pop", "4", "--generations", "2", "--runs", "2",
               "--seed", "1", "--horizon", str(H), "--engine", "batch", "--validation-runs",
               "2", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert (row["kp"], row["ki"]) == (doc["kp"], doc["ki"])
    assert row["tune_J_in_sample"] == doc["J_in_sample"]
    assert row["tune_candidates"] == doc["evaluated_candidates"]
    # every candidate ran on the M = 2 search seeds, within the bound the sweep checks
    assert row["tune_realisations"] == 2 * row["tune_candidates"] > 0
    assert row["tune_realisations"] <= TINY.search_realisations()
    sm = simulate(kp=row["kp"], ki=row["ki"], p_drop=0.3, runs=3, seed=0, horizon=H,
                  engine="batch").stats()
    assert row["J_mean"] == sm.J_mean and row["J_ci95"] == list(sm.J_ci95)
    assert tuned.rows[0]["kp"] != row["kp"]  # the gains are the point's own
    assert tuned.as_dict()["tune"]["common_random_numbers"] is True


def test_tune_with_workers_is_the_same(tuned):
    res = sweep(None, (parse_axis("p_drop=0,0.3"),), runs=3, horizon=H, engine="batch",
                tune=TINY, workers=2)
    assert json.dumps(res.rows) == json.dumps(tuned.rows)


def test_tuned_points_build_from_the_shipped_chart_texts(tmp_path):
    """A tuned point's search builds its diagram from the chart texts the job carries, not
    from the worker's disk (commit 01aa717): here the jobs run after the chart folder is gone.
    Before, the search read the files again (a missing file was an error; an edited one
    searched on the new text while the sweep's runs used the old)."""
    diagram = paper_copy(tmp_path)
    drop_everything(diagram)  # a text no process built before
    axes = (parse_axis("p_drop=0,0.3"),)
    kw = dict(runs=2, horizon=1.0, engine="batch", tune=TINY)
    here = sweep(diagram, axes, **kw)  # type: ignore[arg-type]
    far = sweep(diagram, axes, executor=Elsewhere(str(tmp_path / "charts")),
                **kw)  # type: ignore[arg-type]
    assert json.dumps(far.rows) == json.dumps(here.rows)


def test_tune_progress_advances_once_per_point_on_a_log(monkeypatch, capsys):
    """Off a terminal (capsys's stderr is not one), one progress line per tuned point, in
    points and points/s (a point's search simulates far more than its runs), the last once."""
    monkeypatch.setenv("NCS_FSM_PROGRESS_INTERVAL", "0")
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    assert main(["sweep", "--grid", "p_drop=0,0.1,0.2", "--runs", "2", "--horizon", "1",
                 "--engine", "batch", "--no-cache", "--json", *TINY_ARGS]) == 0
    err = [e for e in capsys.readouterr().err.splitlines() if e.startswith("sweep:")]
    assert err[0].startswith("sweep:   0 % (0/6 runs)"), err  # the start, before any note
    points = [re.search(r"(\d+)/3 points, ", e) for e in err[1:]]
    assert all(points) and all(" points/s" in e and "runs/s" not in e for e in err[1:]), err
    assert [int(m.group(1)) for m in points if m] == [1, 2, 3], err
    assert err[-1].startswith("sweep: 100 % (6/6 runs)"), err


def test_tune_cache_hit_and_settings_in_the_key(tmp_path, capsys):
    base = ["sweep", "--grid", "p_drop=0,0.3", "--runs", "2", "--horizon", "1", "--engine",
            "batch", "--cache", str(tmp_path / "c"), "--json", *TINY_ARGS]
    assert main(base) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["computed_points"] == 2 and first["tune"]["pop_size"] == 4
    # the tune seed is the sweep's + 1: the search seeds are not the run seeds
    assert first["tune"]["seed"] == 1 and first["seed"] == 0
    assert not set(search_seeds(1, 16)) & set(derive_seeds(0, 10_000))
    assert main(base) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["computed_points"], again["cached_points"]) == (0, 2)
    assert again["points"] == first["points"]
    assert main([*base, "--tune-seed", "2"]) == 0  # another search: computed again
    assert json.loads(capsys.readouterr().out)["computed_points"] == 2
    assert main(base[:-len(TINY_ARGS)]) == 0  # fixed gains: other keys
    assert json.loads(capsys.readouterr().out)["computed_points"] == 2


def test_tune_conflicts_and_the_named_limit():
    ax = (parse_axis("p_drop=0,0.3"),)
    with pytest.raises(ParameterError, match="kp may be neither fixed nor swept"):
        sweep(None, ax, runs=2, horizon=H, kp=0.2, tune=TINY)
    with pytest.raises(ParameterError, match="kp may be neither fixed nor swept"):
        sweep(None, (parse_axis("kp=0.1,0.2"),), runs=2, horizon=H, tune=TINY)
    with pytest.raises(ParameterError, match="--chunk: not with --tune"):
        sweep(None, ax, runs=2, horizon=H, chunk=1, tune=TINY)
    with pytest.raises(ParameterError, match="tune pop_size must be a whole number"):
        sweep(None, ax, runs=2, horizon=H, tune=TuneSettings(pop_size=0))
    big = TuneSettings(pop_size=1000, generations=1000, runs=1000)
    with pytest.raises(ParameterError, match=r"limit max_sweep_realisations \(100000000\) "
                                             r"exceeded: 2 points x 2 runs \+ a search"):
        sweep(None, ax, runs=2, horizon=H, tune=big)
    with pytest.raises(ParameterError, match="limit max_sweep_realisations"):
        sweep(None, (parse_axis("p_drop=0:1:1000"),), runs=MAX_SWEEP_REALISATIONS // 500)


def test_cli_tune_options_need_tune(capsys):
    rc = main(["sweep", "--grid", "p_drop=0,0.1", "--tune-pop", "4", "--no-cache"])
    err = capsys.readouterr().err
    assert rc == 2 and "--tune-pop: give --tune too" in err


# ------------------------------------------------------------------------ study files
STUDY = """\
study: small map
axes:
  p_drop: [0, 0.3]
  delay_max: 0:0.2:2
set:
  plant.dead_time: 0.5
runs: 2
seed: 4
horizon: 1
engine: batch
gains: {kp: 0.2, ki: 0.05}
"""
GRID = ["--grid", "p_drop=0,0.3", "--grid", "delay_max=0:0.2:2", "--set", "plant.dead_time=0.5",
        "--runs", "2", "--seed", "4", "--horizon", "1", "--engine", "batch", "--kp", "0.2",
        "--ki", "0.05"]


def _write(tmp_path: Path, text: str, name: str = "study.yaml") -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def _json(capsys, argv):
    assert main(argv) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    for k in ("seconds", "computed_points", "cached_points"):
        doc.pop(k)
    return doc


def test_study_file_is_the_grid_command(tmp_path, capsys):
    path = _write(tmp_path, STUDY + "out: res\nstem: small\n")
    from_file = _json(capsys, ["sweep", "--study", path, "--no-cache", "--json"])
    from_cli = _json(capsys, ["sweep", *GRID, "--no-cache", "--json"])
    assert from_file == from_cli
    assert (tmp_path / "res" / "small.csv").exists()  # out: relative to the study file
    assert (tmp_path / "res" / "small_heatmap.png").exists()
    assert not (tmp_path / "res" / "sweep.csv").exists()


def test_command_line_wins_over_the_study_file(tmp_path, capsys):
    path = _write(tmp_path, STUDY)
    mixed = _json(capsys, ["sweep", "--study", path, "--runs", "3", "--grid", "p_drop=0.1",
                           "--set", "plant.dead_time=0.7", "--kp", "0.3", "--no-cache",
                           "--json"])
    cli = [*GRID]
    cli[cli.index("p_drop=0,0.3")] = "p_drop=0.1"
    cli[cli.index("plant.dead_time=0.5")] = "plant.dead_time=0.7"
    cli[cli.index("--runs") + 1] = "3"
    cli[cli.index("--kp") + 1] = "0.3"
    assert mixed == _json(capsys, ["sweep", *cli, "--no-cache", "--json"])
    assert list(mixed["axes"]) == ["p_drop", "delay_max"]  # the file's axis replaced in place


def test_study_with_tune_and_link(tmp_path, capsys):
    (tmp_path / "loop.yaml").write_text((ROOT / "charts" / "paper_loop.yaml").read_text())
    for chart in ("packet_drop.yaml", "random_delay.yaml", "ooo_removal.yaml"):
        (tmp_path / chart).write_text((ROOT / "charts" / chart).read_text())
    text = ("diagram: loop.yaml\naxes:\n  p_drop: [0.2]\nruns: 2\nhorizon: 1\nengine: batch\n"
            "link:\n"
            "  sc: [links/gilbert_elliott.yaml, random_delay.yaml, ooo_removal.yaml]\n"
            "tune: {pop: 4, generations: 2, runs: 2, seed: 1}\n")
    path = _write(tmp_path, text)
    a = _json(capsys, ["sweep", "--study", path, "--no-cache", "--json"])
    b = _json(capsys, ["sweep", str(tmp_path / "loop.yaml"), "--grid", "p_drop=0.2", "--runs",
                       "2", "--horizon", "1", "--engine", "batch", "--link",
                       "sc=links/gilbert_elliott.yaml,random_delay.yaml,ooo_removal.yaml",
                       "--no-cache", "--json", *TINY_ARGS])
    assert a == b and a["tune"]["seed"] == 1 and "tune_candidates" in a["points"][0]
    c = _json(capsys, ["sweep", "--study", path, "--tune-generations", "1", "--no-cache",
                       "--json"])  # the command line wins, key by key
    assert (c["tune"]["generations"], c["tune"]["pop_size"]) == (1, 4)


BAD = [  # (file text, the one error line after "study.yaml:")
    ("axes: {p_drop: [0]}\nrnus: 3\n", "2: rnus: unknown key 'rnus'; did you mean 'runs'?"),
    ("runs: 3\n", "1: axes: missing required key 'axes'"),
    ("axes: [p_drop]\n", "1: axes: expected a mapping of one axis or more (NAME: values)"),
    ("axes: {}\n", "1: axes: expected a mapping of one axis or more (NAME: values)"),
    ("axes:\n  p_drop: 0:1\n", "2: axes.p_drop: expected START:STOP:COUNT"),
    ("axes:\n  p_drop: 0:1:0\n", "2: axes.p_drop: COUNT must be a whole number >= 1, got '0'"),
    ("axes:\n  p_drop: []\n", "2: axes.p_drop: expected one value or more, got an empty list"),
    ("axes:\n  p_drop: [0, {a: 1}]\n",
     "2: axes.p_drop: value [1]: expected a number or a name, got a mapping"),
    ("axes:\n  p_drop: [0, .nan]\n", "2: axes.p_drop: value [1]: expected a finite number, got "
                                     "nan"),
    ("axes:\n  p_drop: [0.1, 0.1]\n", "2: axes.p_drop: a value is listed twice"),
    ("axes:\n  p_drop: [1, 1.0]\n",
     "2: axes.p_drop: a value is listed twice (1 and 1.0 are one value)"),
    ("axes:\n  n: [1, 9223372036854775809]\n",  # as --grid n=1,9223372036854775809
     "2: axes.n: value [1]: expected a finite number of at most 2**63, got "
     "9223372036854775809..."),
    ("axes:\n  p_drop: 0:1:5000\n",
     "2: axes.p_drop: limit max_axis_values (1000) exceeded: 5000 values"),
    ("axes:\n" + "".join(f"  a{i}: [1]\n" for i in range(MAX_STUDY_AXES + 1)),
     f"2: axes: limit max_study_axes ({MAX_STUDY_AXES}) exceeded: {MAX_STUDY_AXES + 1} axes"),
    ("axes:\n  a: 0:1:200\n  b: 0:1:200\n",
     "2: axes: limit max_sweep_points (10000) exceeded: 40000 points"),
    ("axes: {p_drop: [0]}\nset:\n  kp: [1]\n", "3: set.kp: expected a number, boolean or name, "
                                               "got a list"),
    ("axes: {p_drop: [0]}\nset:\n  p_drop: 0.1\n",
     "3: set.p_drop: 'p_drop' is also an axis; give it in one place"),
    ("axes: {p_drop: [0]}\nlink:\n  sc: 3\n",
     "3: link.sc: expected a list of chart files or a text CHART,CHART,..."),
    ("axes: {p_drop: [0]}\nruns: 0\n", "2: runs: expected a whole number >= 1, got 0"),
    ("axes: {p_drop: [0]}\nseed: x\n", "2: seed: expected a whole number, got 'x'"),
    ("axes: {p_drop: [0]}\nhorizon: -1\n", "2: horizon: expected a positive, finite number, "
                                           "got -1"),
    ("axes: {p_drop: [0]}\nengine: fast\n",
     "2: engine: 'fast' is not one of interpreted, batch, compiled"),
    ("axes: {p_drop: [0]}\nnetwork: yes\n", "2: network: expected true or false, got 'yes'"),
    ("axes: {p_drop: [0]}\ngains: {kp: 1}\n", "2: gains.ki: missing required key 'ki'"),
    ("axes: {p_drop: [0]}\ngains: {kp: 1, ki: x}\n", "2: gains.ki: expected a finite number, "
                                                     "got 'x'"),
    ("axes: {kp: [0.1]}\ngains: {kp: 1, ki: 1}\n",
     "2: gains: kp or ki is also an axis; give it in one place"),
    ("axes: {p_drop: [0]}\ngains: {kp: 1, ki: 1}\ntune: true\n",
     "3: tune: tune searches the gains: give gains or tune, not both"),
    ("axes: {p_drop: [0]}\ntune: 3\n", "2: tune: expected true or a mapping of settings, got a "
                                       "number"),
    ("axes: {p_drop: [0]}\ntune:\n  popp: 3\n",
     "3: tune.popp: unknown key 'popp'; did you mean 'pop'?"),
    ("axes: {p_drop: [0]}\ntune:\n  pop: 0\n", "3: tune.pop: expected a whole number >= 1, got 0"),
    ("axes: {p_drop: [0]}\ntune:\n  bounds: [0, 1, 0]\n",
     "3: tune.bounds: expected [KP_MIN, KP_MAX, KI_MIN, KI_MAX], four finite numbers"),
    ("axes: {p_drop: [0]}\ntune:\n  bounds: [1, 0, 0, 1]\n",
     "3: tune.bounds: expected min < max for both gains, got [1, 0, 0, 1]"),
    ("axes: {p_drop: [0]}\ntune:\n  optimizer: cmaes\n",
     "3: tune.optimizer: 'cmaes' is not one of ga, de"),
    ("axes: {p_drop: [0]}\nstem: a/b\n", "2: stem: a file stem, not a path: 'a/b'"),
    ("axes: {p_drop: [0]}\ndiagram: nosuch.yaml\n",
     "2: diagram: no diagram file 'nosuch.yaml' next to the study file or here"),
    ("- 1\n", "1: expected a mapping, got a list"),
    ("axes: {p_drop: [0}\n", "1: YAML syntax error: "),
    ("axes: {p_drop: !!python/name:os.system x}\n", "1: axes.p_drop: the tag "),
]


@pytest.mark.parametrize("text, line", BAD, ids=[b[1].split(":")[1].strip() + str(i)
                                                 for i, b in enumerate(BAD)])
def test_study_errors_are_located(tmp_path, capsys, text, line):
    path = _write(tmp_path, text)
    with pytest.raises(LoadError) as exc:
        load_study(path)
    assert str(exc.value).startswith(f"{path}:{line}")
    assert len(exc.value.diagnostics) == 1
    assert main(["sweep", "--study", path, "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:{line}") and len(err.strip().splitlines()) == 1


def test_study_errors_are_collected_in_one_pass(tmp_path):
    path = _write(tmp_path, "axes:\n  p_drop: 0:1\nruns: 0\nengine: fast\n")
    with pytest.raises(LoadError) as exc:
        load_study(path)
    assert [d.line for d in exc.value.diagnostics] == [2, 3, 4]


@pytest.mark.parametrize("text, line", [
    ("axes:\n  sc.packet_drop.p: [0, 2]\n",
     "2: axes.sc.packet_drop.p: value 2: parameter 'p' is 2.0, outside its declared range "
     "[0, 1]"),
    ("axes:\n  nosuch: [0, 1]\n", "2: axes.nosuch: every value: diagram 'paper_loop' has no "
     "parameter 'nosuch'"),
    ("axes: {p_drop: [0]}\nset:\n  plant.dead_time: -1\n", "3: set.plant.dead_time: "),
    ("axes: {p_drop: [0]}\nlink:\n  sc: [nosuch.yaml]\n", "3: link.sc: no chart file "
                                                          "'nosuch.yaml'"),
    ("axes: {p_drop: [0]}\nlink:\n  zz: [random_delay.yaml]\n",
     "3: link.zz: diagram 'paper_loop' has no link 'zz'"),
])
def test_study_values_checked_by_the_build_are_located(tmp_path, capsys, text, line):
    path = _write(tmp_path, text + "runs: 1\nhorizon: 1\n")
    assert main(["sweep", "--study", path, "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:{line}") and len(err.strip().splitlines()) == 1, err


EXAMPLES = sorted((ROOT / "docs" / "examples").glob("*.yaml"))


def test_json_schema_agrees_with_the_loader(tmp_path):
    import yaml

    validator = jsonschema.Draft202012Validator(json_schema())
    assert EXAMPLES
    for p in [*EXAMPLES]:
        validator.validate(yaml.safe_load(p.read_text()))
    validator.validate(yaml.safe_load(STUDY))
    schema_checked = ("unknown key", "missing required key", "expected a mapping",
                      "expected a whole number", "expected a positive", "is not one of",
                      "expected true or", "expected [KP_MIN")
    for text, line in BAD:
        if any(s in line for s in schema_checked) and "axes: {" not in text[:7] \
                or "rnus" in text:
            assert not validator.is_valid(yaml.safe_load(text)), text


@pytest.mark.parametrize(("name", "kind", "line"), [("packet_drop.yaml", "chart", 2),
                                                    ("paper_loop.yaml", "diagram", 4)])
def test_a_chart_or_diagram_given_as_a_study_is_one_line(name: str, kind: str, line: int,
                                                         capsys) -> None:  # type: ignore[no-untyped-def]
    """The audit: ``sweep --study charts/packet_drop.yaml`` gave a line per key of the chart."""
    path = str(ROOT / "charts" / name)
    assert main(["sweep", "--study", path, "--no-cache"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}:{line}: this is a {kind}, not a study"), err
