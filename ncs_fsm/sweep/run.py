"""``ncs_fsm.sweep.sweep``: E[J] and the other statistics of a diagram over a grid of parameters.

Every point runs the same ``runs`` realisations: the seeds derived from ``seed`` are the same
at every point (common random numbers), so two points differ by their parameters, not by their
network luck. The work is cut into jobs of at most ``chunk`` realisations of one point, run by
:func:`ncs_fsm.analysis.execution.run_jobs`; a point's per-run figures are put back in seed
order, so its row is the same bits whatever the workers and the chunking. Finished points are
cached by content (:mod:`.cache`) and a rerun computes only the missing ones.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..analysis.execution import Executor, check_backend, run_jobs
from ..analysis.montecarlo import DIVERGENCE_BOUND, finite_means, mean_interval, run_warnings
from ..diagram.build import Diagram, build
from ..diagram.file import DiagramSpec
from ..diagram.values import chart_sources
from ..engine.random import derive_seeds
from ..errors import Diagnostic, LoadError, NcsError, ParameterError, limit_exceeded
from ..simulate import (
    CHUNK,
    LinkStats,
    check_arguments,
    decide_engine,
    delay_steps,
    link_stats,
    load,
    resolve_engine,
    run_plan,
    scenario_overrides,
)
from ..simulate_parts import DiagramBuild, SimPart, run_part
from .cache import PointCache, code_digest, content_key
from .grid import Axis, grid_points

if TYPE_CHECKING:
    from .tune_point import TuneSettings

__all__ = ["MAX_SWEEP_REALISATIONS", "ChunkJob", "SweepResult", "run_chunk", "sweep"]

METRIC_FIELDS = ("IAE", "ISE", "ITAE", "ISCO", "overshoot_pct", "rise_time", "settling_time")
LINK_FIELDS = ("sent", "dropped", "discarded", "received", "in_flight", "delay_mean_s")
MAX_SWEEP_REALISATIONS = 100_000_000  # realisations of one sweep (runs, and searches with --tune)
ProgressFn = Callable[[int, int, int, int], None]  # runs done, runs total, points done, total
CHUNK_LOGS = ("y",)  # logged for every run of a chunk: the step metrics and divergence need y


@dataclass(frozen=True)
class ChunkJob:
    """Realisations ``seeds`` of one point (the unit of work of the execution layer); its
    diagram is built from ``target``, which carries the texts of all the charts the sweep read
    (what that costs per job is measured where :func:`sweep` makes the jobs)."""

    point: int
    target: DiagramBuild  # the point's diagram: the spec, all overrides, the charts' texts
    seeds: tuple[int, ...]
    divergence_bound: float


@dataclass(frozen=True, eq=False)
class ChunkResult:
    per_run: dict[str, np.ndarray]
    diverged: np.ndarray
    links: dict[str, LinkStats]
    overflow: dict[str, int]
    gains: tuple[Any, Any]
    engine: str  # what ran (auto: the compiled or the batch engine)


def run_chunk(job: ChunkJob) -> ChunkResult:
    """Simulate one job (module level, so that worker processes can run it): the point's
    diagram is built once per worker (:meth:`~ncs_fsm.simulate_parts.DiagramBuild.diagram`:
    the chunks of a point that a worker runs share it) and the job's runs go through
    :func:`~ncs_fsm.simulate_parts.run_part` as simulate()'s do, logging only the plant output
    ``y`` of every run (the step metrics and the divergence test need it; a sweep keeps no
    envelope)."""
    d = job.target.diagram()
    runs = len(job.seeds)
    full, chunk = run_plan(d, runs, 0, CHUNK, CHUNK_LOGS)
    res = run_part(SimPart(job.target, job.divergence_bound, full, job.seeds, 0, 0, chunk,
                           runs, envelopes=False), d)
    links = {name: link_stats(name, cnts, delay_steps(d)) for name, cnts in res.counts.items()}
    return ChunkResult(res.per_run, res.diverged, links, res.overflow,
                       (d.params.get("kp"), d.params.get("ki")), res.engine)


def point_row(point: Mapping[str, Any], parts: list[ChunkResult], bound: float) -> dict[str, Any]:
    """The row of one point from its chunks in seed order (JSON types only)."""
    per_run = {k: np.concatenate([p.per_run[k] for p in parts]) for k in parts[0].per_run}
    diverged = np.concatenate([p.diverged for p in parts])
    runs = int(diverged.size)
    mean, std, ci95 = mean_interval(per_run["J"])
    means, _ = finite_means({k: per_run[k] for k in METRIC_FIELDS if k in per_run})
    overflow: dict[str, int] = {}
    for p in parts:
        for name, k in p.overflow.items():
            overflow[name] = overflow.get(name, 0) + k
    links = {}
    for name in sorted(parts[0].links):
        mine = [p.links[name] for p in parts]
        hist = max(m.delay_counts.size for m in mine)
        links[name] = link_stats(name, mine, hist - 1).mean()
    n_bad = int(diverged.sum())
    row: dict[str, Any] = {**point, "kp": parts[0].gains[0], "ki": parts[0].gains[1],
                           "runs": runs, "J_mean": mean, "J_std": std, "J_ci95": list(ci95)}
    row.update({f"{k}_mean": v for k, v in means.items()})
    row.update({"diverged": n_bad, "diverged_fraction": n_bad / runs, "unstable": n_bad > 0,
                "links": {name: {f: st[f] for f in LINK_FIELDS} for name, st in links.items()},
                "lost_packets": {k: v for k, v in sorted(overflow.items()) if v},
                "warnings": run_warnings(n_bad, runs, bound, overflow)})
    return json.loads(json.dumps(row, allow_nan=True))  # exactly what a cached row reads back


@dataclass(frozen=True, eq=False)
class SweepResult:
    """The rows of a sweep in grid order, and how they were obtained."""

    axes: tuple[Axis, ...]
    rows: list[dict[str, Any]]
    seeds: tuple[int, ...]
    seed: int
    computed: int  # points simulated by this call
    cached: int  # points read from the cache
    seconds: float
    engine: str | None  # what ran ("batch+compiled" for both); None: nothing ran (all cached)
    settings: dict[str, Any] = field(default_factory=dict)
    engine_reason: str = ""  # why the default engine ("auto") took the one that ran

    @property
    def runs(self) -> int:
        return len(self.seeds)

    def as_dict(self) -> dict[str, Any]:
        return {"points": self.rows, "axes": {a.name: list(a.values) for a in self.axes},
                "runs_per_point": self.runs, "seed": self.seed,
                "common_random_numbers": True, "engine": self.engine,
                "engine_reason": self.engine_reason,
                "computed_points": self.computed, "cached_points": self.cached,
                "seconds": self.seconds, **self.settings}

    def warnings(self) -> list[str]:
        return [f"{_point_text(r, self.axes)}: {w}" for r in self.rows for w in r["warnings"]]


def _point_text(row: Mapping[str, Any], axes: tuple[Axis, ...]) -> str:
    return ", ".join(f"{a.name}={row[a.name]}" for a in axes)


def _same(v: Any) -> str:
    """A value for the cache key: 0 and 0.0 are the same parameter value."""
    return repr(float(v)) if isinstance(v, int | float) and not isinstance(v, bool) else repr(v)


Where = Mapping[str, tuple[str, int, str]]  # parameter -> (file, line, place) in a study file


def _located(where: Where, name: str, msg: str) -> LoadError:
    file, line, place = where[name]
    return LoadError([Diagnostic(file, line, place, msg)])


def _error_text(axis: str, exc: NcsError) -> str:
    """The message of a grid value's error: a diagram's own located error (LoadError) kept,
    without the ``--set NAME=VALUE: `` the build puts before it."""
    if isinstance(exc, LoadError) and exc.diagnostics:
        more = len(exc.diagnostics) - 1
        msg = str(exc.diagnostics[0]) + (f" (and {more} more)" if more else "")
    else:
        msg = str(exc)
    head = f"--set {axis}="
    return msg.split(": ", 1)[1] if msg.startswith(head) and ": " in msg else msg


def _grid_error(axis: str, values: Sequence[Any], text: str, where: Where) -> Diagnostic:
    """One line for the bad ``values`` of an axis that have error ``text``: one value
    (``--grid NAME=VALUE: ...``), or every value of the axis when each has the same error (an
    unknown name: ``--grid NAME: ...``); located at the axis of a study file if it has one."""
    one = len(values) == 1
    if axis in where:
        file, line, place = where[axis]
        return Diagnostic(file, line, place,
                          f"{f'value {values[0]}' if one else 'every value'}: {text}")
    return Diagnostic(f"--grid {axis}={values[0]}" if one else f"--grid {axis}", 0, "", text)


def _fixed_error(exc: ParameterError, where: Where) -> NcsError:
    """A fixed override's error, located in a study file when it names ``--set NAME=...``."""
    msg = str(exc)
    for name in where:
        if msg.startswith(f"--set {name}=") and ": " in msg:
            return _located(where, name, msg.split(": ", 1)[1])
    return exc


def _check_tune(tune: TuneSettings, fixed: Mapping[str, Any], axes: tuple[Axis, ...],
                base_step: float | None, chunk: int | None, d: Diagram) -> str:
    """The name of the pi block whose gains ``--tune`` searches; ParameterError for what
    cannot go with it."""
    from ..tune.objective import pi_block

    tune.check()
    for name in ("kp", "ki"):
        if name in fixed or any(a.name == name for a in axes):
            raise ParameterError(f"--tune searches the gains: {name} may be neither fixed "
                                 "nor swept")
    if base_step is not None:
        raise ParameterError("--base-step: not with --tune (the tuner runs at the diagram's "
                             "base step)")
    if chunk is not None:
        raise ParameterError("--chunk: not with --tune (a tuned point is one job)")
    if d.cost is None:
        raise ParameterError(f"--tune: diagram '{d.spec.name}' has no cost block to minimise")
    return pi_block(d).name


def sweep(diagram: str | DiagramSpec | None, axes: tuple[Axis, ...], *, runs: int = 16,
          seed: int = 0, sets: Mapping[str, Any] | None = None, kp: float | None = None,
          ki: float | None = None, p_drop: float | None = None, delay_max: float | None = None,
          delay_law: str | None = None, horizon: float | None = None,
          base_step: float | None = None, network: bool = True, engine: str | None = None,
          workers: int = 1, chunk: int | None = None, cache_dir: str | None = None,
          scheduler: str | None = None, dask_workers: int | None = None,
          divergence_bound: float = DIVERGENCE_BOUND, tune: TuneSettings | None = None,
          where: Where | None = None, progress: ProgressFn | None = None,
          executor: Executor | None = None) -> SweepResult:
    """Run ``runs`` realisations at every point of the grid ``axes`` (see the module text).

    ``sets`` and the scenario keywords are fixed overrides, as :func:`ncs_fsm.simulate`
    takes them; a grid axis may not also be fixed. Every grid value is checked (by building the
    diagram with it) before anything is simulated; a bad one raises ParameterError naming
    ``--grid NAME=VALUE`` (LoadError at ``where[NAME]``, a study file's line of the axis or
    fixed override, when given; LoadError of one line per value when several are bad).
    ``chunk``: realisations per job (default: a whole point).
    ``workers`` local processes, or Dask: ``scheduler`` (``tcp://HOST:PORT``) or
    ``dask_workers`` (a local cluster), see :mod:`ncs_fsm.analysis.execution_dask`, or an
    open ``executor`` (:func:`ncs_fsm.analysis.execution.open_executor`, left open).
    ``tune``: tune the gains at every point first (:mod:`.tune_point`; one job per point).
    """
    from .tune_point import TuneJob, run_tune_point, tuned_row

    started = time.perf_counter()
    where = where or {}
    check_arguments(dict(runs=runs, keep=0, chunk=chunk or 1, seed=seed, kp=kp, ki=ki,
                         p_drop=p_drop, delay_max=delay_max, horizon=horizon,
                         base_step=base_step, divergence_bound=divergence_bound,
                         delay_law=delay_law))
    check_backend(workers, scheduler, dask_workers, executor)  # before the grid builds
    if not axes:
        raise ParameterError("--grid: give at least one axis (NAME=START:STOP:COUNT)")
    points = grid_points(axes)
    per_point = runs + (tune.search_realisations() if tune is not None else 0)
    if per_point * len(points) > MAX_SWEEP_REALISATIONS:
        what = f"{len(points)} points x {runs} runs" + (
            f" + a search of up to {tune.search_realisations()} realisations (pop x "
            "(generations + 1) x runs)" if tune is not None else "")
        raise ParameterError("runs: " + limit_exceeded("max_sweep_realisations",
                                                       MAX_SWEEP_REALISATIONS, what))
    engine = resolve_engine(engine, 2)
    spec = load(diagram)
    fixed = scenario_overrides(spec, sets or {}, {"kp": kp, "ki": ki, "p_drop": p_drop,
                                                  "delay_max": delay_max,
                                                  "delay_law": delay_law}, as_options=True)
    for a in axes:
        if a.name in fixed:
            raise ParameterError(f"--grid {a.name}: also given a fixed value (--set or its own "
                                 "option); give it in one place")
    def check(overrides: dict[str, Any]) -> Diagram:
        return build(spec, overrides, network=network, horizon=horizon, base_step=base_step,
                     engine="batch" if engine == "auto" else engine)

    with chart_sources() as texts:  # every chart a point reads: shipped with the jobs
        try:
            d = check(fixed)  # the fixed overrides' own errors first
        except ParameterError as exc:
            raise _fixed_error(exc, where) from None
        bad = []  # one line per bad value, all of them in one pass
        for a in axes:
            errs = []
            for v in a.values:
                try:
                    check({**fixed, a.name: v})
                except (ParameterError, LoadError) as exc:
                    errs.append((v, _error_text(a.name, exc)))
            if len(errs) > 1 and len(errs) == len(a.values) and len({t for _, t in errs}) == 1:
                bad.append(_grid_error(a.name, a.values, errs[0][1], where))  # the name's
            else:
                bad.extend(_grid_error(a.name, (v,), t, where) for v, t in errs)
    if len(bad) == 1 and bad[0].line == 0:
        raise ParameterError(str(bad[0]))
    if bad:
        raise LoadError(bad)
    if tune is not None and tune.seed is None:
        tune = dataclasses.replace(tune, seed=seed + 1)  # search seeds apart from the runs'
    pi = _check_tune(tune, fixed, axes, base_step, chunk, d) if tune is not None else ""
    seeds = tuple(derive_seeds(seed, runs))
    base_key = {"version": __version__, "code": code_digest(), "engine": engine,
                "diagram": repr(spec),
                "charts": {n: content_key({"m": repr(cb.model)}) for n, cb in d.charts.items()},
                "fixed": sorted((k, _same(v)) for k, v in fixed.items()),
                "seeds": content_key({"s": list(seeds)}), "network": network,
                "horizon": horizon, "base_step": base_step, "bound": divergence_bound}
    if tune is not None:  # only then: the keys of sweeps at fixed gains stay as they were
        base_key["tune"] = tune.as_dict()
    cache = PointCache(cache_dir)
    keys = [content_key({**base_key, "point": sorted((k, _same(v)) for k, v in p.items())})
            for p in points]
    rows: list[dict[str, Any] | None] = [cache.get(k) for k in keys]
    rows = [r if r is None else {**r, **json.loads(json.dumps(p))}  # 0 as given, not 0.0
            for r, p in zip(rows, points, strict=True)]
    todo = [i for i, r in enumerate(rows) if r is None]
    size = runs if chunk is None or tune is not None else chunk
    from ..engine.jit.choice import workers_of

    # on the code of most of the work: a chunk's runs (probes, y of every run), under --tune
    # the search's evaluations (no probes, no logs; tune decides on the same code)
    probes, full = (False, ()) if tune is not None else (True, run_plan(d, runs, 0, CHUNK,
                                                                        CHUNK_LOGS)[0])
    if todo:
        run_engine, why = decide_engine(engine, d, len(todo) * per_point * d.ticks, probes,
                                        full, workers_of(workers, dask_workers, executor))
    else:  # every point read from the cache: no code to generate to decide
        run_engine, why = "", "every point was read from the cache"
    # Every job carries the texts of all the charts (workers need no chart file). Measured
    # (bench/sweep_jobs.py, paper diagram, 36 points x 200 runs, one job per point): +8.5 kB
    # of a 14.9 kB pickled job, +20 us of pickling per job, and in transfer to 2 workers
    # +10 us (local pool) and +0.1-0.2 ms (local Dask) per job, against 0.12 s of CPU for the
    # job's run on the compiled engine (1.6 s on the batch engine): under 0.2 %, so they are
    # not sent apart.
    targets = {i: DiagramBuild(spec, tuple({**fixed, **points[i]}.items()), network,
                               run_engine, base_step, horizon, tuple(sorted(texts.items())))
               for i in todo}
    jobs: list[Any] = [ChunkJob(i, targets[i], seeds[lo:lo + size], divergence_bound)
                       for i in todo for lo in range(0, runs, size)]
    if tune is not None:
        jobs = [TuneJob(j.point, j, tune, pi) for j in jobs]
    parts: dict[int, dict[int, Any]] = {i: {} for i in todo}
    n_parts = -(-runs // size)
    state = {"runs": 0, "points": len(points) - len(todo)}
    ran: set[str] = set()
    total = len(todo) * runs

    def done(j: int, res: Any) -> None:
        job = jobs[j]
        got = parts[job.point]
        got[j] = res
        chunk_res = res.chunk if tune is not None else res
        ran.add(chunk_res.engine)
        state["runs"] += runs if tune is not None else len(job.seeds)
        if len(got) == n_parts:
            ordered = [got[k] for k in sorted(got)]
            row = point_row(points[job.point], [r.chunk if tune is not None else r
                                                 for r in ordered], divergence_bound)
            if tune is not None:
                row = tuned_row(row, res)
            cache.put(keys[job.point], row)
            rows[job.point] = row
            del parts[job.point]
            state["points"] += 1
        if progress is not None:
            progress(state["runs"], total, state["points"], len(points))

    if progress is not None:
        progress(0, total, state["points"], len(points))
    if jobs:
        run_jobs(run_tune_point if tune is not None else run_chunk, jobs, done,
                 workers=workers, scheduler=scheduler, dask_workers=dask_workers,
                 executor=executor)
    assert all(r is not None for r in rows)
    settings: dict[str, Any] = {
        "network": network, "horizon": d.horizon, "base_step": d.base_step,
        "diagram": spec.name, "fixed": {k: v for k, v in fixed.items()},
        "divergence_bound": divergence_bound}
    if tune is not None:
        settings["tune"] = {**tune.as_dict(), "common_random_numbers": True,
                            "search_seeds": "the same at every point: search_seeds(seed, runs)"}
    return SweepResult(axes, [r for r in rows if r is not None], seeds, seed, len(todo),
                       len(points) - len(todo), time.perf_counter() - started,
                       "+".join(sorted(ran)) if ran else run_engine or None, settings, why)
