"""Logs written by a simulation: CSV and MATLAB .mat hold the same arrays; PNG figures exist and
are non-empty images."""

from __future__ import annotations

import struct
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import scipy.io

from ncs_fsm.analysis.export import packet_table, read_csv, write_outputs
from ncs_fsm.analysis.plots import all_figures
from ncs_fsm.simulate import PAPER_J, SimulationResult, simulate

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def export(res: SimulationResult, out: Path) -> tuple[list[str], list[str]]:
    meta = res.summary().as_dict()
    meta.pop("links")
    files = write_outputs(str(out), res.t, res.signals, res.traces, res.per_run, meta)
    figs = all_figures(str(out), res.t, res.signals, res.traces, res.J, PAPER_J, title="test")
    return files, figs


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimulationResult, Path]:
    res = simulate(horizon=5.0, runs=3, seed=4, p_drop=0.2)
    out = tmp_path_factory.mktemp("out")
    export(res, out)
    return res, out


def loadmat(path: Path) -> dict:
    return scipy.io.loadmat(str(path), simplify_cells=True)


def test_files_written(written: tuple[SimulationResult, Path]) -> None:
    _, out = written
    names = {p.name for p in out.iterdir()}
    assert names == {"signals.csv", "packets_sc.csv", "packets_ca.csv", "runs.csv",
                     "ncs_run.mat", "step_response.png", "packet_delays.png",
                     "cost_distribution.png"}


def test_signals_csv_equals_the_result(written: tuple[SimulationResult, Path]) -> None:
    res, out = written
    csv = read_csv(str(out / "signals.csv"))
    assert list(csv) == ["t", "r", "y", "u", "e", "y_rx", "u_rx"]
    np.testing.assert_array_equal(csv["t"], res.t)  # floats round-trip exactly
    for name in ("r", "y", "u", "e", "y_rx", "u_rx"):
        np.testing.assert_array_equal(csv[name], res.signals[name][0], err_msg=name)


def test_mat_holds_the_same_arrays_as_the_csv(written: tuple[SimulationResult, Path]) -> None:
    _, out = written
    mat = loadmat(out / "ncs_run.mat")
    csv = read_csv(str(out / "signals.csv"))
    assert set(mat["signals"]) == set(csv)
    for name, col in csv.items():
        np.testing.assert_array_equal(np.atleast_1d(mat["signals"][name]), col, err_msg=name)
    for link in ("sc", "ca"):
        table = read_csv(str(out / f"packets_{link}.csv"))
        mt = mat["packets"][link]
        assert set(mt) == set(table)
        assert len(table["seq"]) == 50
        for name, col in table.items():
            np.testing.assert_array_equal(np.atleast_1d(mt[name]).astype(float), col,
                                          err_msg=f"{link}.{name}")
    runs = read_csv(str(out / "runs.csv"))
    np.testing.assert_array_equal(runs["run"], [0, 1, 2])
    for name, col in runs.items():
        if name != "run":
            np.testing.assert_array_equal(np.atleast_1d(mat["runs"][name]), col, err_msg=name)


def test_runs_and_meta_match_the_result(written: tuple[SimulationResult, Path]) -> None:
    res, out = written
    runs = read_csv(str(out / "runs.csv"))
    for name, arr in res.per_run.items():
        np.testing.assert_array_equal(runs[name], arr, err_msg=name)
    meta = loadmat(out / "ncs_run.mat")["meta"]
    assert meta["J_mean"] == res.summary().J_mean and meta["runs"] == 3
    assert meta["kp"] == 0.1563 and meta["delay_law"] == "uniform"


def test_packet_table_flags(written: tuple[SimulationResult, Path]) -> None:
    res, out = written
    for link in ("sc", "ca"):
        tr = res.traces[link]
        tab = packet_table(link, tr)
        csv = read_csv(str(out / f"packets_{link}.csv"))
        for name in tab:
            np.testing.assert_array_equal(csv[name], tab[name].astype(float), err_msg=name)
        np.testing.assert_array_equal(tab["seq"], np.arange(50))
        np.testing.assert_allclose(tab["sent_t"], np.arange(50) * 0.1, rtol=0, atol=1e-12)
        dropped = tab["dropped"] == 1
        assert 0 < dropped.sum() < 50
        assert np.isnan(tab["delay"][dropped]).all()
        assert (tab["received"][dropped] == 0).all() and (tab["discarded"][dropped] == 0).all()
        rec = tab["received"] == 1
        assert rec.sum() > 10
        assert not (rec & (tab["discarded"] == 1)).any()
        steps = tab["ooo_removal_t"][rec] / 0.1
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # passed at packet instants
        ok = ~np.isnan(tab["delay"])
        assert (tab["delay"][ok] >= 0).all() and (tab["delay"][ok] < 0.2 + 1e-12).all()
        np.testing.assert_allclose(tab["random_delay_t"][ok] - tab["packet_drop_t"][ok],
                                   tab["delay"][ok], atol=1e-12)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    return w, h


@pytest.mark.parametrize("name", ["step_response.png", "packet_delays.png",
                                  "cost_distribution.png"])
def test_figures_are_non_empty_pngs(written: tuple[SimulationResult, Path], name: str) -> None:
    _, out = written
    path = out / name
    assert path.stat().st_size > 10_000
    w, h = png_size(path)
    assert w >= 300 and h >= 300
    img = matplotlib.image.imread(str(path))
    rgb = img[..., :3]
    assert float(rgb.std()) > 0.02  # not a blank canvas
    assert (rgb.min(axis=-1) < 0.5).mean() > 0.005  # some drawn (dark or coloured) pixels


def test_single_run_and_network_free_outputs(tmp_path: Path) -> None:
    res = simulate(horizon=2.0, network=False)
    files, figs = export(res, tmp_path)
    assert {Path(f).name for f in files} == {"signals.csv", "runs.csv", "ncs_run.mat"}
    assert [Path(f).name for f in figs] == ["step_response.png"]  # no links, one run
    mat = loadmat(tmp_path / "ncs_run.mat")
    np.testing.assert_array_equal(mat["signals"]["y"], res.signals["y"][0])
    assert np.atleast_1d(mat["runs"]["J"])[0] == res.J[0]
