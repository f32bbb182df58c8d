"""``ncs-fsm sweep`` and :func:`ncs_fsm.sweep.sweep`: the grid, common random numbers, the
identity of the results whatever the workers and chunking, the content cache, outputs and
figures, and one-line errors (exit code 2). Small: few points, few runs, 1 s horizons."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from execution_helpers import AtPoint, DiesOnce

from ncs_fsm.analysis.execution import run_jobs
from ncs_fsm.cli import main
from ncs_fsm.errors import ParameterError
from ncs_fsm.simulate import simulate
from ncs_fsm.sweep import Axis, grid_points, parse_axis, sweep
from ncs_fsm.sweep.export import flat_row
from ncs_fsm.sweep.figures import _boundary, fig_heatmap, fig_lines

H = 1.0  # horizon (s) of every sweep here
AXES = (parse_axis("p_drop=0:0.4:3"), parse_axis("delay_max=0,0.2"))


def test_parse_axis_range_and_list():
    assert parse_axis("p_drop=0:0.4:9").values == (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35,
                                                   0.4)
    assert parse_axis("delay_max=0,0.1,0.5").values == (0, 0.1, 0.5)
    assert parse_axis("delay_law=uniform,constant").values == ("uniform", "constant")
    assert parse_axis("sc.packet_drop.p=0.3:0.3:1").values == (0.3,)


@pytest.mark.parametrize("text, part", [
    ("p_drop", "expected NAME=START:STOP:COUNT"),
    ("p_drop=0:1", "expected START:STOP:COUNT"),
    ("p_drop=0:1:0", "COUNT must be a whole number >= 1"),
    ("p_drop=0:1:2.5", "COUNT must be a whole number >= 1"),
    ("p_drop=0:1:5000", "limit max_axis_values (1000) exceeded"),
    ("p_drop=0.1,,0.2", "empty value"),
    ("p_drop=0.1,0.1", "listed twice"),
    ("p_drop=1,1.0", "a value is listed twice (1 and 1.0 are one value)"),  # one cache key
    ("p_drop=0,nan", "finite"),
])
def test_parse_axis_errors(text, part):
    with pytest.raises(ParameterError, match="--grid") as exc:
        parse_axis(text)
    assert part in str(exc.value)


def test_grid_order_and_limits():
    pts = grid_points(AXES)
    assert pts == [{"p_drop": p, "delay_max": d} for p in (0.0, 0.2, 0.4) for d in (0, 0.2)]
    with pytest.raises(ParameterError, match="given twice"):
        grid_points((AXES[0], AXES[0]))
    big = Axis("a", tuple(range(101)))
    with pytest.raises(ParameterError, match="max_sweep_points"):
        grid_points((big, Axis("b", tuple(range(100)))))


def _rows(res):
    return json.dumps(res.rows, allow_nan=True)


@pytest.fixture(scope="module")
def serial():
    return sweep(None, AXES, runs=5, seed=3, horizon=H, engine="batch")


def test_point_is_simulate_with_common_seeds(serial):
    """Each point is exactly ``simulate`` with the same runs and seed (the same seeds at every
    point: common random numbers), and the packet drops do not depend on delay_max."""
    assert serial.computed == 6 and serial.runs == 5
    row = serial.rows[3]
    assert (row["p_drop"], row["delay_max"]) == (0.2, 0.2)
    sm = simulate(runs=5, seed=3, horizon=H, engine="batch", p_drop=0.2, delay_max=0.2).stats()
    assert row["J_mean"] == sm.J_mean and row["J_ci95"] == list(sm.J_ci95)
    assert row["links"]["sc"]["dropped"] == sm.links["sc"]["dropped"]
    assert row["ITAE_mean"] == sm.means["ITAE"]
    same_drop = [r["links"]["sc"]["dropped"] for r in serial.rows]
    assert same_drop[2] == same_drop[3] and same_drop[4] == same_drop[5]
    assert same_drop[0] == 0 and same_drop[4] > 0
    assert row["diverged"] == 0 and row["unstable"] is False and row["warnings"] == []


@pytest.mark.parametrize("workers, chunk", [(2, None), (2, 2), (1, 3)])
def test_same_bits_whatever_workers_and_chunks(serial, workers, chunk):
    res = sweep(None, AXES, runs=5, seed=3, horizon=H, engine="batch", workers=workers,
                chunk=chunk)
    assert _rows(res) == _rows(serial)


def test_cache_computes_only_what_is_missing(tmp_path, serial):
    cache = str(tmp_path / "cache")
    kw = dict(runs=5, seed=3, horizon=H, engine="batch", cache_dir=cache)
    first = sweep(None, AXES[:1], **kw)
    assert (first.computed, first.cached) == (3, 0)
    again = sweep(None, AXES[:1], **kw)
    assert (again.computed, again.cached) == (0, 3)
    assert _rows(again) == _rows(first)
    wider = sweep(None, (parse_axis("p_drop=0,0.1,0.2,0.4"),), **kw)
    assert (wider.computed, wider.cached) == (1, 3)
    other_seed = sweep(None, AXES[:1], **{**kw, "seed": 4})
    assert other_seed.computed == 3
    fixed = sweep(None, AXES[:1], **{**kw, "sets": {"delay_max": 0.2}})
    assert fixed.computed == 3  # another fixed override is another content
    assert [r["J_mean"] for r in fixed.rows] == [r["J_mean"] for r in serial.rows[1::2]]
    files = [f for _, _, fs in os.walk(cache) for f in fs]
    assert len(files) == 3 + 1 + 3 + 3


def test_all_cached_decides_no_engine(tmp_path, monkeypatch, capsys):
    """A sweep whose every point is in its cache runs nothing, so it generates no code to
    choose an engine (the auto choice would), and says so: engine None (JSON null, not an
    engine's name), "no engine (...)" in the text."""
    kw = dict(runs=3, seed=3, horizon=H, cache_dir=str(tmp_path), engine="auto")
    assert sweep(None, AXES[:1], **kw).computed == 3
    from ncs_fsm.engine.jit import choice

    def no_choice(*a, **k):
        raise AssertionError("the engine was decided with nothing to run")

    monkeypatch.setattr(choice, "choose_for", no_choice)
    again = sweep(None, AXES[:1], **kw)
    assert (again.computed, again.engine) == (0, None)  # JSON null: no engine name
    assert again.engine_reason == "every point was read from the cache"
    # the CLI, on the same cache: its header line says so, --json has "engine": null
    cli = ["sweep", "--grid", "p_drop=0:0.4:3", "--runs", "3", "--seed", "3", "--horizon",
           str(H), "--cache", str(tmp_path)]
    assert main(cli) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert ", no engine (every point was read from the cache); " in head, head
    assert main([*cli, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["engine"], out["engine_reason"], out["computed_points"]) == (
        None, "every point was read from the cache", 0)


def test_run_jobs_by_index():
    got: dict[int, int] = {}
    run_jobs(abs, [-3, 1, -2, 7], got.__setitem__, workers=2)
    assert got == {0: 3, 1: 1, 2: 2, 3: 7}
    with pytest.raises(ParameterError, match="workers"):
        run_jobs(abs, [1], got.__setitem__, workers=0)


def test_grid_value_errors_are_located():
    with pytest.raises(ParameterError, match=r"^--grid sc\.packet_drop\.p=2: .*\[0, 1\]"):
        sweep(None, (parse_axis("sc.packet_drop.p=0,2"),), runs=2, horizon=H)
    with pytest.raises(ParameterError, match=r"^--grid nope=1: diagram 'paper_loop' has no "):
        sweep(None, (parse_axis("nope=1"),), runs=2, horizon=H)
    with pytest.raises(ParameterError, match="also given a fixed value"):
        sweep(None, (parse_axis("p_drop=0,0.1"),), runs=2, horizon=H, p_drop=0.2)


def test_a_name_no_value_can_have_is_one_line(capsys):
    """An axis whose every value has the same error (its name is not a parameter) is one line
    naming ``--grid NAME``, not a line per value; values with errors of their own keep one line
    each, and other axes' lines follow."""
    assert main(["sweep", "--grid", "nosuch=0,1,2", "--no-cache", "--horizon", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --grid nosuch: diagram 'paper_loop' has no parameter 'nosuch'; "
                   "allowed: delay_law, delay_max, delay_mean, ki, kp, ooo_period, p_drop, "
                   "packet_period, ratio"], err
    assert main(["sweep", "--grid", "p_drop=2,3", "--grid", "nosuch=1,2", "--no-cache",
                 "--horizon", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert [e.split(":", 1)[0] for e in err] == ["--grid p_drop=2", "--grid p_drop=3",
                                                 "--grid nosuch"], err


def test_grid_values_the_diagram_rejects_name_the_grid(capsys):
    """A value the diagram's loader rejects (LoadError, located in the diagram file) is still
    attributed to ``--grid NAME=VALUE``: one line per bad value, all of them, exit 2."""
    assert main(["sweep", "--grid", "p_drop=-1,0,2", "--no-cache", "--horizon", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert [e.split(":", 1)[0].removeprefix("error: ") for e in err] == [
        "--grid p_drop=-1", "--grid p_drop=2"], err
    assert all("outside its declared range [0, 1]" in e for e in err)
    assert main(["sweep", "--grid", "plant.dead_time=0,-1", "--no-cache", "--horizon",
                 "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("--grid plant.dead_time=0: ") and "algebraic loop" in err[0]
    assert err[1].startswith("--grid plant.dead_time=-1: ") and len(err) == 2, err


def test_cli_json_csv_figures(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["sweep", "--grid", "p_drop=0,0.3", "--grid", "kp=0.1563,8", "--runs", "3",
               "--horizon", "4", "--engine", "batch", "--no-cache", "--out", str(out),
               "--json"])
    cap = capsys.readouterr()
    assert rc == 0
    doc = json.loads(cap.out)
    assert doc["common_random_numbers"] is True and doc["runs_per_point"] == 3
    pts = doc["points"]
    assert [(p["p_drop"], p["kp"]) for p in pts] == [(0, 0.1563), (0, 8), (0.3, 0.1563),
                                                     (0.3, 8)]
    assert len(pts[0]["J_ci95"]) == 2 and pts[0]["J_ci95"][0] <= pts[0]["J_mean"]
    assert [p["unstable"] for p in pts] == [False, True, False, True]
    assert pts[1]["diverged_fraction"] == 1.0 and "diverged" in cap.err
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 5 and lines[0].startswith("p_drop,kp,ki,runs,J_mean,J_std,J_ci95_lo")
    typed = [json.loads(x) for x in (out / "sweep.jsonl").read_text().splitlines()]
    assert typed == pts
    assert (out / "sweep_heatmap.png").stat().st_size > 1000


def test_cli_text_and_cache(tmp_path, capsys):
    args = ["sweep", "--grid", "delay_max=0,0.2", "--runs", "2", "--horizon", str(H),
            "--engine", "batch", "--cache", str(tmp_path / "c")]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "common random numbers: the same 2 run seeds" in text and "2 point(s) computed" in text
    assert main(args) == 0
    assert "0 point(s) computed, 2 read from the cache" in capsys.readouterr().out


@pytest.mark.parametrize("args, part", [
    (["--grid", "p_drop=0:1"], "--grid 'p_drop=0:1': expected START:STOP:COUNT"),
    ([], "give at least one --grid"),
    (["--grid", "sc.packet_drop.p=0,2"], "--grid sc.packet_drop.p=2:"),
    (["--grid", "p_drop=0,0.1", "--set", "p_drop=0.2"], "also given a fixed value"),
])
def test_cli_errors_one_line_exit_2(tmp_path, capsys, args, part):
    rc = main(["sweep", "--runs", "2", "--horizon", str(H), "--no-cache", *args])
    err = capsys.readouterr().err
    assert rc == 2 and part in err and len(err.strip().splitlines()) == 1


def test_cli_out_checked_before_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["sweep", "--grid", "p_drop=0,0.1", "--no-cache", "--out", str(blocker)])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and "not a directory" in err
    rc = main(["sweep", "--grid", "p_drop=0,0.1", "--cache", str(blocker / "sub")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: --cache")
    for option in ("--out", "--cache"):  # an empty path is not "no path"
        rc = main(["sweep", "--grid", "p_drop=0,0.1", option, ""])
        err = capsys.readouterr().err
        assert rc == 2 and f"argument {option}: expected a path, got an empty one" in err
    study = tmp_path / "s.yaml"  # a study file's out: at its line
    study.write_text(f"axes:\n  p_drop: [0, 0.1]\nout: {blocker}\n")
    rc = main(["sweep", "--study", str(study), "--no-cache"])
    err = capsys.readouterr().err
    assert rc == 2 and err == f"error: {study}:3: out {blocker}: exists and is not a directory\n"


def _row(j, bad):
    return {"J_mean": j, "J_ci95": [j - 1, j + 1], "unstable": bad}


def test_figures_mark_the_stability_boundary():
    a = Axis("kp", (1, 2, 3))
    fig = fig_lines(a, [_row(1.0, False), _row(2.0, False), _row(1e7, True)])
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "stability boundary" in labels
    assert [ln.get_xdata()[0] for ln in ax.lines if ln.get_label() == "stability boundary"] \
        == [2.5]
    fig = fig_lines(Axis("kp", (1, 2, 3, 4, 5)), [_row(9.0, True), _row(1.0, False),
                                                  _row(2.0, False), _row(9.0, True),
                                                  _row(3.0, False)])
    lines = [ln for ln in fig.axes[0].lines if ln.get_color() == "r" and ln.get_ls() == "--"]
    assert [ln.get_xdata()[0] for ln in lines] == [1.5, 3.5, 4.5]  # every change of status
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()].count(
        "stability boundary") == 1
    bad = np.array([[False, False, True], [False, True, True]])
    assert sorted(_boundary(bad)) == [((0.5, 0.5), (0.5, 1.5)), ((0.5, 1.5), (0.5, 0.5)),
                                      ((1.5, 1.5), (-0.5, 0.5))]
    rows = [_row(float(i + 1), bool(b)) for i, b in enumerate(bad.T.ravel())]
    fig = fig_heatmap(a, Axis("delay_max", (0, 0.2)), rows)
    assert fig.axes[0].get_xlabel() == "kp" and len(fig.axes[0].patches) == 3


def test_line_figure_bands_the_interval_of_the_stable_points_only():
    """The band of the line figure spans each stable point's 95 % interval of E[J] and leaves
    out the diverging points (whose interval is not a cost)."""
    fig = fig_lines(Axis("kp", (1, 2, 3)), [_row(1.0, False), _row(2.0, False), _row(1e7, True)])
    (band,) = [c for c in fig.axes[0].collections if c.get_label() == "95 % interval of E[J]"]
    (path,) = band.get_paths()
    xy = path.vertices
    for x, lo, hi in ((1, 0.0, 2.0), (2, 1.0, 3.0)):  # the stable points and their intervals
        ys = xy[np.isclose(xy[:, 0], x), 1]
        assert min(ys) == lo and max(ys) == hi
    assert xy[:, 0].max() == 2.0 and xy[:, 1].max() == 3.0  # nothing of the diverging point


def test_flat_row():
    row = {"p_drop": 0.1, "J_ci95": [1.0, 2.0], "links": {"sc": {"dropped": 3.0}},
           "lost_packets": {"q": 2, "r": 1}, "warnings": ["a", "b"]}
    assert flat_row(row) == {"p_drop": 0.1, "J_ci95_lo": 1.0, "J_ci95_hi": 2.0,
                             "link.sc.dropped": 3.0, "lost_packets": 3, "warnings": "a; b"}


def _die_once(job):
    """Job ``(marker, x)``: the first time a job with a marker runs, its worker dies."""
    marker, x = job
    if marker and not os.path.exists(marker):
        with open(marker, "w"):
            pass
        os._exit(1)
    return x * x


def test_dead_worker_costs_only_its_jobs(tmp_path):
    jobs = [("", 1), ("", 2), (str(tmp_path / "die"), 3), ("", 4), ("", 5)]
    got: dict[int, int] = {}
    calls = []

    def done(i, r):
        assert i not in got  # every result handed over once
        calls.append(i)
        got[i] = r

    run_jobs(_die_once, jobs, done, workers=2)
    assert got == {0: 1, 1: 4, 2: 9, 3: 16, 4: 25} and len(calls) == 5


def _always_die(job):
    os._exit(1)


def test_job_that_always_kills_its_worker_is_reported():
    with pytest.raises(ParameterError, match="limit max_job_attempts"):
        run_jobs(_always_die, [1, 2], lambda i, r: None, workers=2)


def test_sweep_survives_a_dead_worker(tmp_path, monkeypatch, serial):
    import ncs_fsm.sweep.run as sweep_run

    marker = str(tmp_path / "died")
    monkeypatch.setattr(sweep_run, "run_chunk", DiesOnce("run_chunk", marker, AtPoint(4)))
    res = sweep(None, AXES, runs=5, seed=3, horizon=H, engine="batch", workers=2, chunk=3)
    assert os.path.exists(marker)  # a worker did die
    assert _rows(res) == _rows(serial)


def test_cli_backends_exclude_each_other_and_need_dask(monkeypatch, capsys):
    import ncs_fsm.analysis.execution_dask as ed

    rc = main(["sweep", "--grid", "p_drop=0,0.1", "--workers", "2", "--dask-workers", "2"])
    err = capsys.readouterr().err
    assert rc == 2 and "--workers and --dask-workers exclude each other" in err
    monkeypatch.setattr(ed, "available", lambda: False)
    rc = main(["sweep", "--grid", "p_drop=0,0.1", "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert rc == 2 and "--scheduler: Dask is not installed" in err
    assert len(err.strip().splitlines()) == 1
    with pytest.raises(ParameterError, match="Dask is not installed"):
        ed.run_jobs_dask(abs, [1], lambda i, r: None, workers=1)


def test_cli_progress_lines(monkeypatch, capsys):
    """Progress goes to stderr with the points done and a rate; the last line once."""
    monkeypatch.setenv("NCS_FSM_PROGRESS_INTERVAL", "0")
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    assert main(["sweep", "--grid", "p_drop=0,0.1,0.2", "--runs", "2", "--horizon", "1",
                 "--engine", "batch", "--no-cache", "--json"]) == 0
    err = [e for e in capsys.readouterr().err.splitlines() if e.startswith("sweep:")]
    assert any("1/3 points" in e for e in err) and "3/3 points" in err[-1], err
    assert err[-1].startswith("sweep: 100 % (6/6 runs)") and " runs/s" in err[-1]
    assert sum(e.startswith("sweep: 100 %") for e in err) == 1, err


def test_cli_progress_counts_the_runs_computed(monkeypatch, capsys, tmp_path):
    """With points read from the cache, the bar counts the runs computed (4 of the 2 points
    left), not the grid's 6; the points count the cached ones too."""
    monkeypatch.setenv("NCS_FSM_PROGRESS_INTERVAL", "0")
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    args = ["--runs", "2", "--horizon", "1", "--engine", "batch", "--json",
            "--cache", str(tmp_path)]
    assert main(["sweep", "--grid", "p_drop=0", *args]) == 0
    capsys.readouterr()
    assert main(["sweep", "--grid", "p_drop=0,0.1,0.2", *args]) == 0
    err = [e for e in capsys.readouterr().err.splitlines() if e.startswith("sweep:")]
    assert err[-1].startswith("sweep: 100 % (4/4 runs)") and "3/3 points" in err[-1], err


def test_progress_rate_has_significant_digits(monkeypatch):
    """A slow rate is not printed as '0 runs/s'; under --tune the rate is in points/s."""
    import time

    from ncs_fsm.cli.sweep import _SweepProgress

    class Bar:
        total = 10.0
        notes: list[str] = []

        def note(self, text):
            self.notes.append(text)

        def callback(self, done, total):
            pass

    clock = iter([0.0, 100.0, 0.0, 100.0])
    monkeypatch.setattr(time, "perf_counter", lambda: next(clock))
    p = _SweepProgress(Bar())  # type: ignore[arg-type]
    p(0, 10, 0, 5)
    p(3, 10, 1, 5)
    t = _SweepProgress(Bar(), tuned=True)  # type: ignore[arg-type]
    t(0, 10, 1, 5)  # one point read from the cache
    t(4, 10, 3, 5)
    assert Bar.notes[1] == "1/5 points, 0.03 runs/s"
    assert Bar.notes[3] == "3/5 points, 0.02 points/s"
