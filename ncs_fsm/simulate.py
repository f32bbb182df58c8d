"""``ncs_fsm.simulate``: run a diagram (the paper loop by default) over one or many realisations.

Realisation ``i`` uses the i-th seed derived from ``seed``; every chart instance draws from its
own stream keyed by that seed and its name (``sc.packet_drop``, ...), so a realisation is the same
whichever engine, chunking or process runs it.

Limits (checked before anything is allocated, reported by name): :data:`MAX_HORIZON_STEPS`
base steps per run, :data:`MAX_RUNS` runs, :data:`MAX_LOG_VALUES` logged values held at once.
A run whose J is not finite or above ``divergence_bound`` (or whose plant output is) counts as
diverged (:mod:`ncs_fsm.analysis.montecarlo`).
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .analysis.execution import Executor, check_backend
from .analysis.montecarlo import (
    DIVERGENCE_BOUND,
    Envelope,
    EnvelopeSum,
    finite_means,
    mean_interval,
    run_warnings,
    shape_text,
)
from .analysis.summary import Summary
from .blocks.probe import LinkCounts, PacketTrace
from .diagram.build import Diagram
from .diagram.file import DiagramSpec, load_diagram_spec
from .diagram.links import Chain, replace_links
from .diagram.values import MAX_HORIZON_STEPS
from .engine.random import derive_seeds
from .errors import ParameterError, limit_exceeded
from .resources import CHARTS_DIR  # the shipped charts: installed package data or charts/
from .simulate_parts import DiagramBuild, SimOptions, run_parts

PAPER_LOOP = os.path.join(CHARTS_DIR, "paper_loop.yaml")
PAPER_GAINS = (0.1563, 0.0939)
PAPER_J = 5.1713

# MAX_HORIZON_STEPS (1,000,000 base steps of one run) is checked by the diagram builder
MAX_RUNS = 1_000_000  # realisations of one simulate() call
CHUNK = 1000  # realisations simulated side by side at most, by default
MAX_LOG_VALUES = 20_000_000  # logged float64 values held at once (160 MB): kept runs + a chunk

# simulate() keyword -> diagram parameter
SCENARIO_PARAMS = {"kp": "kp", "ki": "ki", "p_drop": "p_drop", "delay_max": "delay_max",
                   "delay_law": "delay_law"}
METRICS = ("J", "IAE", "ISE", "ITAE", "ISCO", "overshoot_pct", "rise_time", "settling_time")
ENVELOPE_SIGNALS = ("r", "y", "u")  # logged for every run, for the mean and band over runs

__all__ = ["MAX_HORIZON_STEPS", "MAX_LOG_VALUES", "MAX_RUNS", "METRICS", "PAPER_GAINS",
           "PAPER_J", "PAPER_LOOP", "LinkStats", "SimulationResult", "Summary", "link_stats",
           "check_simulation", "load", "simulate"]


@dataclass(frozen=True, eq=False)
class LinkStats:
    """Per-run packet counts of one link (arrays of shape (runs,)) and the pooled delays."""

    name: str
    stages: tuple[str, ...]
    sent: np.ndarray
    dropped: np.ndarray  # never left the first stage (packet drop)
    discarded: np.ndarray  # reached the last stage, which stepped since, but never passed it
    received: np.ndarray  # delivered by the last stage
    in_flight: np.ndarray  # still inside the link at the horizon
    delay_counts: np.ndarray  # histogram of delays (stage 0 -> stage 1), in base steps
    base_step: float

    def mean(self) -> dict[str, float]:
        d = {k: float(np.mean(getattr(self, k))) for k in ("sent", "dropped", "discarded",
                                                           "received", "in_flight")}
        n = self.delay_counts.sum()
        steps = np.arange(self.delay_counts.size)
        d["delay_mean_s"] = float((steps * self.delay_counts).sum() / n * self.base_step) \
            if n else math.nan
        return d

    def totals(self) -> dict[str, int]:
        """Packet counts summed over all runs."""
        return {k: int(np.sum(getattr(self, k))) for k in ("sent", "dropped", "discarded",
                                                           "received", "in_flight")}


def link_stats(name: str, counts: Sequence[LinkCounts | LinkStats],
               max_delay_steps: int) -> LinkStats:
    """One link's counts over all chunks of a simulation (or over the LinkStats of parts)."""
    def cat(field: str) -> np.ndarray:
        return np.concatenate([getattr(c, field) for c in counts])

    hist = np.zeros(max_delay_steps + 1, dtype=np.int64)
    for c in counts:
        n = min(hist.size, c.delay_counts.size)
        hist[:n] += c.delay_counts[:n]
    return LinkStats(name, counts[0].stages, cat("sent"), cat("dropped"), cat("discarded"),
                     cat("received"), cat("in_flight"), hist, counts[0].base_step)


LinkParams = dict[str, tuple[tuple[str, dict[str, Any]], ...]]


@dataclass(frozen=True, eq=False, repr=False)
class SimulationResult:
    """Named arrays of a simulation. ``signals[name]`` has shape (kept runs, ticks) and holds
    runs 0 .. kept-1; the per-run figures (``J``, ``IAE``, ..., ``overshoot_pct``) and
    ``diverged`` have shape (runs,); ``envelopes[name]`` is the mean and band of a signal over
    all runs that did not diverge."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    per_run: dict[str, np.ndarray]
    links: dict[str, LinkStats]
    traces: dict[str, PacketTrace]  # the kept runs
    seeds: tuple[int, ...]
    scenario: dict[str, Any]
    diagram: Diagram = field(repr=False)
    seconds: float = 0.0
    overflow: dict[str, int] = field(default_factory=dict)  # block -> packets lost, all runs
    diverged: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    envelopes: dict[str, Envelope] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)  # what the caller set
    link_params: LinkParams = field(default_factory=dict)  # per link: (stage, parameters)
    divergence_bound: float = DIVERGENCE_BOUND
    engine_reason: str = ""  # why the default engine ("auto") took the one that ran

    def warnings(self) -> list[str]:
        """Runs that diverged, and packets a finite queue or frame lost, if any."""
        return run_warnings(int(self.diverged.sum()), self.runs, self.divergence_bound,
                            self.overflow)

    @property
    def runs(self) -> int:
        return len(self.seeds)

    @property
    def kept(self) -> int:
        """Runs whose signals and packet tables are kept (runs 0 .. kept-1)."""
        return next(iter(self.signals.values())).shape[0] if self.signals else 0

    @property
    def J(self) -> np.ndarray:
        return self.per_run["J"]

    def __getattr__(self, name: str) -> Any:
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name][0]
        raise AttributeError(name)

    def __repr__(self) -> str:
        sc = self.scenario
        return (f"SimulationResult(diagram={sc.get('diagram')!r}, runs={self.runs}, "
                f"kept={self.kept}, horizon={sc.get('horizon')!r}, ticks={self.t.size}, "
                f"t: {tuple(self.t.shape)}, signals={shape_text(self.signals)}, "
                f"per_run={shape_text(self.per_run)}, links={sorted(self.links)}, "
                f"diverged={int(self.diverged.sum())})")

    def stats(self) -> Summary:
        """The statistics over the runs (a value object; :meth:`summary` is its text)."""
        n = self.J.size
        mean, std, ci95 = mean_interval(self.J)
        means, stds = finite_means({k: v for k, v in self.per_run.items() if k != "J"})
        return Summary(n, self.scenario.get("kp"), self.scenario.get("ki"), mean, std,
                       ci95, means,
                       {k: v.mean() for k, v in self.links.items()},
                       {k: v for k, v in self.scenario.items() if k not in ("kp", "ki")},
                       self.seconds, stds, int(self.diverged.sum()), self.divergence_bound,
                       {k: v.totals() for k, v in self.links.items()}, dict(self.overrides),
                       dict(self.link_params))

    def summary(self) -> str:
        """A readable table of the statistics (returned, not printed)."""
        return self.stats().table()


def load(diagram: str | DiagramSpec | None = None) -> DiagramSpec:
    if isinstance(diagram, DiagramSpec):
        return diagram
    return load_diagram_spec(diagram or PAPER_LOOP)


# ---------------------------------------------------------------------------- argument checks

def _real(name: str, v: Any, *, low: float | None = None, high: float | None = None,
          low_open: bool = False, what: str = "") -> float:
    """A finite real number within [low, high] (or (low, high] with ``low_open``)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ParameterError(f"{name}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ParameterError(f"{name}: expected a finite number, got {v!r}")
    if low is not None and (x < low or (low_open and x == low)):
        rel = ">" if low_open else ">="
        raise ParameterError(f"{name} must be {rel} {low:g}{what}, got {v!r}")
    if high is not None and x > high:
        raise ParameterError(f"{name} must be <= {high:g}{what}, got {v!r}")
    return x


def _whole(name: str, v: Any, low: int, high: int | None = None, limit: str = "") -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise ParameterError(f"{name}: expected a whole number, got {v!r}")
    n = int(v)
    if n < low:
        raise ParameterError(f"{name} must be at least {low}, got {n}")
    if high is not None and n > high:
        raise ParameterError(f"{name}: " + limit_exceeded(limit, high, f"{name} = {n}"))
    return n


ENGINES = ("interpreted", "batch", "compiled")


def resolve_engine(engine: str | None, runs: int) -> str:
    """The engine of a run: ``engine`` checked, or the default: the interpreted engine for one
    run, else ``"auto"`` (decided by the job at its top, :func:`decide_engine`: the compiled
    engine when its code is cached or the job is long enough to pay for the compile, else the
    batch engine) or ``"batch"`` without numba."""
    from .engine.jit import available

    if engine is None:
        if runs <= 1:
            return "interpreted"
        return "auto" if available() else "batch"
    if engine not in ENGINES and engine != "auto":
        raise ParameterError(f"engine must be one of {', '.join(map(repr, ENGINES))}, "
                             f"not {engine!r}")
    if engine == "compiled" and not available():
        raise ParameterError("the compiled engine needs numba (pip install numba)")
    return engine


def check_arguments(kw: dict[str, Any]) -> None:
    """The checks of :func:`simulate`'s keyword arguments (ParameterError naming the argument)."""
    _whole("runs", kw["runs"], 1, MAX_RUNS, "max_runs")
    _whole("keep", kw["keep"], 0)
    _whole("chunk", kw["chunk"], 1)
    if isinstance(kw["seed"], bool) or not isinstance(kw["seed"], numbers.Integral):
        raise ParameterError(f"seed: expected a whole number, got {kw['seed']!r}")
    for name in ("kp", "ki"):
        if kw[name] is not None:
            _real(name, kw[name])
    if kw["p_drop"] is not None:
        _real("p_drop", kw["p_drop"], low=0.0, high=1.0, what=" (a probability)")
    if kw["delay_max"] is not None:
        _real("delay_max", kw["delay_max"], low=0.0, what=" (seconds)")
    if kw["horizon"] is not None:
        _real("horizon", kw["horizon"], low=0.0, low_open=True, what=" (seconds)")
    if kw["base_step"] is not None:
        _real("base_step", kw["base_step"], low=0.0, low_open=True, what=" (seconds)")
    if kw["divergence_bound"] is not None:
        _real("divergence_bound", kw["divergence_bound"], low=0.0, low_open=True)
    if kw["delay_law"] is not None and not isinstance(kw["delay_law"], str):
        raise ParameterError(f"delay_law: expected a name, got {kw['delay_law']!r}")


def _chunk_size(chunk: int, keep: int, n_log: int, n_full: int, ticks: int) -> int:
    """The chunk that keeps the logged values within :data:`MAX_LOG_VALUES` (never 0)."""
    kept = keep * n_log * ticks
    if kept > MAX_LOG_VALUES:
        raise ParameterError("keep: " + limit_exceeded(
            "max_log_values", MAX_LOG_VALUES, f"{keep} kept run(s) x {n_log} logged signal(s) "
            f"x {ticks} steps = {kept} values; keep fewer runs or shorten the horizon"))
    if n_full == 0:
        return chunk
    return max(1, min(chunk, (MAX_LOG_VALUES - kept) // (n_full * ticks)))


def run_plan(d: Diagram, runs: int, keep: int, chunk: int,
             signals: tuple[str, ...] = ENVELOPE_SIGNALS) -> tuple[tuple[str, ...], int]:
    """The signals logged for every run (those of ``signals`` that ``d`` logs: the plant output
    ``y`` gives the step metrics and the divergence test) and the chunk that keeps ``keep`` of
    ``runs`` runs and the logged values within :data:`MAX_LOG_VALUES`."""
    logged = [n for n, _, _ in d.log]
    full = tuple(n for n in signals if n in logged)
    return full, _chunk_size(chunk, min(keep, runs), len(logged), len(full), d.ticks)


def delay_steps(d: Diagram, swapped: bool = False) -> int:
    """The last bin (base steps) of the links' delay histograms: the diagram's ``delay_max``,
    or up to 1000 steps when the links were swapped (their delays need not keep to it)."""
    dmax = d.params.get("delay_max")
    if isinstance(dmax, int | float) and not swapped:
        return min(int(round(float(dmax) / d.base_step)) + 1, d.ticks + 1)
    return min(1000, d.ticks + 1)


# ---------------------------------------------------------------------------------- simulate

def _link_params(d: Diagram) -> LinkParams:
    return {link: tuple((name.split(".", 1)[1], dict(d.charts[name].params))
                        for name in names if name in d.charts)
            for link, names in sorted(d.links.items())}


def _cat_traces(parts: list[dict[str, PacketTrace]]) -> dict[str, PacketTrace]:
    parts = [p for p in parts if p]
    if len(parts) <= 1:
        return parts[0] if parts else {}
    out = {}
    for name, first in parts[0].items():
        out[name] = PacketTrace(first.stages,
                                np.concatenate([p[name].sent for p in parts], axis=0),
                                np.concatenate([p[name].seen for p in parts], axis=1),
                                first.base_step, first.last_rate, first.ticks)
    return out


def scenario_overrides(spec: DiagramSpec, sets: Mapping[str, Any], given: Mapping[str, Any],
                       *, as_options: bool = False) -> dict[str, Any]:
    """``sets`` plus the scenario keywords ``given`` (kp, p_drop, ...) that are not None, as
    diagram parameters (:data:`SCENARIO_PARAMS`). A keyword whose parameter the diagram lacks
    raises ParameterError naming it (as ``--p-drop`` with ``as_options``)."""
    out = dict(sets)
    names = dict(spec.parameters)
    for key, value in given.items():
        if value is None:
            continue
        pname = SCENARIO_PARAMS[key]
        if pname not in names:
            needed = f"--{key.replace('_', '-')}" if as_options else key
            raise ParameterError(f"diagram '{spec.name}' has no parameter '{pname}' "
                                 f"(needed by {needed})")
        out[pname] = value
    return out


def simulate(diagram: str | DiagramSpec | None = None, *, kp: float | None = None,
             ki: float | None = None, p_drop: float | None = None,
             delay_max: float | None = None, delay_law: str | None = None,
             horizon: float | None = None, runs: int = 1, seed: int = 0,
             sets: Mapping[str, Any] | None = None, network: bool = True,
             engine: str | None = None, base_step: float | None = None, keep: int = 1,
             chunk: int = CHUNK, progress: Callable[[int, int], None] | None = None,
             divergence_bound: float = DIVERGENCE_BOUND,
             links: Mapping[str, Chain] | None = None,
             run_seeds: Sequence[int] | None = None, workers: int = 1,
             scheduler: str | None = None, dask_workers: int | None = None,
             executor: Executor | None = None) -> SimulationResult:
    """Run ``runs`` realisations of a diagram and return named arrays and statistics.

    ``keep``: runs whose signals and packet tables are returned (runs 0 .. keep-1).
    ``chunk``: realisations simulated side by side at most (lowered automatically to hold at
    most ``MAX_LOG_VALUES`` logged values). ``progress(done, total)`` is called as the runs
    advance (in run-steps). ``links``: link name -> its new chain of charts, replacing the
    diagram's (:func:`ncs_fsm.diagram.links.replace_links`). ``run_seeds``: the realisations'
    own seeds (then ``runs`` is their number and ``seed`` is only reported), for a caller that
    splits one set of seeds into parts (:mod:`ncs_fsm.sweep`). Bad arguments raise
    :class:`ParameterError` naming the argument.

    The runs go through the execution layer (:mod:`ncs_fsm.analysis.execution`): in this
    process (``workers=1``), on ``workers`` local processes, on a Dask cluster
    (``scheduler="tcp://HOST:PORT"``) or a local one of ``dask_workers`` processes, or on an
    ``executor`` the caller opened. The result is the same bits on any of them, with any
    number of workers and any ``chunk`` (:mod:`ncs_fsm.simulate_parts`).
    """
    runs, engine, spec, overrides, d, target = _checked_build(dict(
        diagram=diagram, kp=kp, ki=ki, p_drop=p_drop, delay_max=delay_max,
        delay_law=delay_law, horizon=horizon, runs=runs, seed=seed, sets=sets,
        network=network, engine=engine, base_step=base_step, keep=keep, chunk=chunk,
        divergence_bound=divergence_bound, links=links, run_seeds=run_seeds,
        workers=workers, scheduler=scheduler, dask_workers=dask_workers, executor=executor))
    logged = [n for n, _, _ in d.log]
    full, chunk = run_plan(d, runs, keep, chunk)
    from .engine.jit.choice import workers_of

    engine, why = decide_engine(engine, d, runs * d.ticks, full=full,
                                workers=workers_of(workers, dask_workers, executor))
    d, target = d.set_engine(engine), replace(target, engine=engine)  # no second build
    seeds = derive_seeds(seed, runs) if run_seeds is None else [int(x) for x in run_seeds]
    started = time.perf_counter()
    parts = run_parts(d, target, seeds, SimOptions(divergence_bound, full, min(keep, runs), chunk),
                      progress, workers, scheduler, dask_workers, executor)
    per = {k: [p.per_run[k] for p in parts] for k in parts[0].per_run}
    counts_all = {k: [c for p in parts for c in p.counts[k]] for k in d.probes}
    kept_parts = [k for p in parts for k in p.kept]
    trace_parts = [tr for p in parts for tr in p.traces]
    bad_parts = [p.diverged for p in parts]
    overflow: dict[str, int] = {}
    for p in parts:
        for name, lost in p.overflow.items():
            overflow[name] = overflow.get(name, 0) + lost
    sums = {name: EnvelopeSum(d.ticks) for name in full}
    for name, acc in sums.items():
        with np.errstate(all="ignore"):
            for p in parts:
                for blk in p.blocks[name]:
                    acc.merge(*blk)
                if name in p.bands:
                    acc.bound(*p.bands[name])
    per_run = {k: np.concatenate(v) for k, v in per.items() if v}
    kept_signals = {k: np.concatenate([p[k] for p in kept_parts], axis=0) for k in logged} \
        if kept_parts else {k: np.zeros((0, d.ticks)) for k in logged}
    per_link = {name: link_stats(name, cnts, delay_steps(d, bool(links)))
                for name, cnts in counts_all.items()}
    scenario = {k: d.params.get(v) for k, v in SCENARIO_PARAMS.items() if v in d.params}
    engine = "+".join(sorted({p.engine for p in parts}))  # what ran
    scenario.update({"horizon": d.horizon, "network": network, "engine": engine, "seed": seed,
                     "base_step": d.base_step, "diagram": spec.name})
    return SimulationResult(parts[0].t, kept_signals, per_run, per_link, _cat_traces(trace_parts),
                            tuple(seeds), scenario, d, time.perf_counter() - started, overflow,
                            np.concatenate(bad_parts), {k: s.result() for k, s in sums.items()},
                            overrides, _link_params(d) if network else {}, divergence_bound,
                            why)


def decide_engine(engine: str, d: Diagram, lane_ticks: int, probes: bool = True,
                  full: tuple[str, ...] = (), workers: int = 1) -> tuple[str, str]:
    """A job's engine, decided once at its top (simulate, sweep, tune), and why: ``engine``
    itself with no reason, or under ``"auto"`` the compiled or the batch engine by the work to
    do (``lane_ticks`` over the whole job, shared by ``workers`` processes), on the code of a
    run of ``d`` (built with any engine) with the link probes (``probes``) and ``full`` logged
    for every lane, as the job's runs (:mod:`.engine.jit.choice`)."""
    if engine != "auto":
        return engine, ""
    from .engine.jit.choice import choose_for

    choice = choose_for(d, lane_ticks, probes, full, workers)
    return choice.engine, choice.reason


_SIMULATE = inspect.signature(simulate)  # the arguments check_simulation takes


def check_simulation(diagram: str | DiagramSpec | None = None, **kw: Any) -> Diagram:
    """What :func:`simulate` (same arguments) checks before it runs a realisation: the
    arguments, the backend keywords and the diagram's build with the overrides, raising as it
    would; the diagram built. The CLI calls it before it starts a backend."""
    bound = _SIMULATE.bind(diagram, **kw)
    bound.apply_defaults()
    return _checked_build(dict(bound.arguments))[4]


def _checked_build(a: dict[str, Any]) -> tuple[int, str, DiagramSpec, dict[str, Any], Diagram,
                                               DiagramBuild]:
    """The checks and the build of simulate (its arguments ``a``): runs, engine, spec,
    overrides, diagram, and what the workers build it from (with the texts of the charts it
    read: workers need no chart file)."""
    runs = len(a["run_seeds"]) if a["run_seeds"] is not None else a["runs"]
    check_arguments({"runs": runs, **{k: a[k] for k in (
        "keep", "chunk", "seed", "kp", "ki", "p_drop", "delay_max", "horizon", "base_step",
        "divergence_bound", "delay_law")}})
    check_backend(a["workers"], a["scheduler"], a["dask_workers"], a["executor"])
    engine = resolve_engine(a["engine"], runs)
    spec = load(a["diagram"])
    if a["links"]:
        spec = replace_links(spec, a["links"])
    overrides = scenario_overrides(spec, a["sets"] or {}, {
        k: a[k] for k in ("kp", "ki", "p_drop", "delay_max", "delay_law")})
    d, target = DiagramBuild(spec, tuple(overrides.items()), a["network"], engine,
                             a["base_step"], a["horizon"]).noted()
    return runs, engine, spec, overrides, d, target
