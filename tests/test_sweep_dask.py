"""The Dask backend of ``sweep``: a local cluster of two worker processes, and a real
``dask scheduler`` with ``dask worker`` processes started as commands on loopback, give the
same bits as the serial sweep; a Dask worker that dies mid-sweep costs only its chunk. Skipped
when Dask (``distributed``) is not installed (the extra ``ncs_fsm[dask]``)."""

from __future__ import annotations

import json
import os

import pytest

pytest.importorskip("distributed")

from execution_helpers import AtPoint, DiesOnce, dask_commands  # noqa: E402

from ncs_fsm.sweep import parse_axis, sweep  # noqa: E402

AXES = (parse_axis("p_drop=0,0.3"), parse_axis("delay_max=0,0.2"))
KW = dict(runs=4, seed=5, horizon=1.0, engine="batch")


def _rows(res):
    return json.dumps(res.rows, allow_nan=True)


@pytest.fixture(scope="module")
def serial():
    return sweep(None, AXES, **KW)


def test_local_dask_cluster_same_bits(serial):
    res = sweep(None, AXES, dask_workers=2, chunk=3, **KW)
    assert _rows(res) == _rows(serial)


def test_dead_dask_worker_costs_only_its_chunk(tmp_path, monkeypatch, serial):
    import ncs_fsm.sweep.run as sweep_run

    marker = str(tmp_path / "died")
    monkeypatch.setattr(sweep_run, "run_chunk", DiesOnce("run_chunk", marker, AtPoint(2)))
    res = sweep(None, AXES, dask_workers=2, chunk=2, **KW)
    assert os.path.exists(marker)  # a worker did die
    assert _rows(res) == _rows(serial)


def test_dask_scheduler_and_worker_commands(serial):
    with dask_commands("--nworkers", "2", "--nthreads", "1") as (addr, _procs):
        res = sweep(None, AXES, scheduler=addr, chunk=3, **KW)
    assert _rows(res) == _rows(serial)
