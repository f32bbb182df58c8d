"""The sweep's chunk jobs run on the execution layer's parts (:mod:`ncs_fsm.simulate_parts`):
a worker builds a point's diagram once for all the chunks of that point it runs
(:meth:`~ncs_fsm.simulate_parts.DiagramBuild.diagram`, a per-worker memo keyed by content),
builds it from the chart texts the job carries, and the rows are the same bits whatever the
chunking; simulate()'s parts share one build per worker the same way, and the memo keeps the
values used last. Small: batch engine, 1 s horizons, a few runs."""

from __future__ import annotations

import json
import os
import threading

from execution_helpers import Elsewhere

from ncs_fsm.analysis import execution
from ncs_fsm.chart import yamlio
from ncs_fsm.simulate import simulate
from ncs_fsm.simulate_parts import DiagramBuild
from ncs_fsm.sweep import parse_axis, sweep

AXIS = (parse_axis("p_drop=0.1,0.3"),)
KW = dict(runs=6, seed=2, horizon=1.0, engine="batch")


def _count_builds(monkeypatch, log: str | None = None) -> list[dict]:
    """Count the diagrams the jobs build (in this process, or by line in ``log`` from forked
    workers), with a fresh memo."""
    builds: list[dict] = []
    real = DiagramBuild.build

    def counting(self):
        if log is None:
            builds.append(dict(self.overrides))
        else:
            with open(log, "a") as f:
                f.write(json.dumps([os.getpid(), dict(self.overrides)["p_drop"]]) + "\n")
        return real(self)

    monkeypatch.setattr(DiagramBuild, "build", counting)
    monkeypatch.setattr(execution, "_MEMO", threading.local())
    return builds


def test_a_point_is_built_once_for_its_chunks(monkeypatch):
    """Three chunks per point, run in this process: two builds (one per point), not six; the
    rows are those of one job per point."""
    whole = sweep(None, AXIS, **KW)
    builds = _count_builds(monkeypatch)
    res = sweep(None, AXIS, chunk=2, **KW)
    assert [b["p_drop"] for b in builds] == [0.1, 0.3]
    assert json.dumps(res.rows) == json.dumps(whole.rows)


def test_a_worker_builds_a_point_once_from_the_shipped_texts(monkeypatch, tmp_path):
    """On two forked workers, each worker builds a point at most once for the chunks of it it
    runs (fewer builds than jobs), and from the texts the job carries: the chart files are
    unreadable while the jobs run (the sweep read them before)."""
    whole = sweep(None, AXIS, **KW)
    log = str(tmp_path / "builds.txt")
    _count_builds(monkeypatch, log)
    opened = yamlio.read_text_file
    reading = {"allowed": True}

    def read(path: str) -> str:
        assert reading["allowed"], f"a worker read {path} from the disk"
        return opened(path)

    monkeypatch.setattr(yamlio, "read_text_file", read)
    real_run = execution.LocalExecutor.run

    def run_without_disk(self, fn, jobs, done):
        reading["allowed"] = False  # the workers fork from here
        try:
            return real_run(self, fn, jobs, done)
        finally:
            reading["allowed"] = True

    monkeypatch.setattr(execution.LocalExecutor, "run", run_without_disk)
    res = sweep(None, AXIS, chunk=1, workers=2, **KW)
    assert json.dumps(res.rows) == json.dumps(whole.rows)
    with open(log) as f:
        lines = [tuple(json.loads(x)) for x in f]
    assert len(lines) == len(set(lines)), lines  # a (worker, point) built once
    assert {p for _, p in lines} == {0.1, 0.3}
    assert len(lines) <= 4 < 12  # 2 workers x 2 points at most, for 12 jobs


def test_worker_memo_keeps_the_last_used_values(monkeypatch):
    """worker_memo keeps the MEMO_SIZE keys used last: a key used again is kept over older
    ones, the newest value is never the one dropped, and a dropped key is made again."""
    monkeypatch.setattr(execution, "_MEMO", threading.local())
    made: list[int] = []

    def get(k: int) -> int:
        return execution.worker_memo(str(k), lambda: made.append(k) or k * 10)

    for k in range(execution.MEMO_SIZE):
        assert get(k) == k * 10
    assert get(0) == 0  # used again: now the newest
    assert get(execution.MEMO_SIZE) == execution.MEMO_SIZE * 10  # drops key 1, the oldest
    made.clear()
    assert [get(k) for k in (execution.MEMO_SIZE, 0, 2)] == [execution.MEMO_SIZE * 10, 0, 20]
    assert made == []  # all three kept
    get(1)
    assert made == [1]  # key 1 was dropped


class _Counting(Elsewhere):
    """Elsewhere (each job pickled and unpickled, run here), counting the jobs."""

    jobs = 0

    def run(self, fn, jobs, done):  # type: ignore[no-untyped-def]
        self.jobs += len(jobs)
        super().run(fn, jobs, done)


def test_the_parts_of_a_simulation_share_one_build_per_worker(monkeypatch, tmp_path):
    """simulate()'s parts of one diagram run on one worker build it once there (the memo), not
    once per part: two builds in all (the caller's, which notes the chart texts, and the
    worker's) for six parts."""
    builds = _count_builds(monkeypatch)
    ex = _Counting(str(tmp_path / "nothing"))
    simulate(runs=12, seed=1, horizon=1.0, engine="batch", chunk=2, executor=ex)
    assert ex.jobs == 6 and len(builds) == 2
