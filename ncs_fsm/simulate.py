"""``ncs_fsm.simulate``: run a diagram (the paper loop by default) over one or many realisations.

Realisation ``i`` uses the i-th seed derived from ``seed``; every chart instance draws from its
own stream keyed by that seed and its name (``sc.packet_drop``, ...), so a realisation is the same
whichever engine, chunking or process runs it.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .analysis.metrics import step_metrics
from .blocks.probe import LinkCounts, PacketTrace
from .diagram.build import Diagram, build
from .diagram.file import DiagramSpec, load_diagram_spec
from .diagram.schedule import run
from .engine.random import derive_seeds
from .errors import ParameterError

CHARTS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "charts")
PAPER_LOOP = os.path.join(CHARTS_DIR, "paper_loop.yaml")
PAPER_GAINS = (0.1563, 0.0939)
PAPER_J = 5.1713

# simulate() keyword -> diagram parameter
SCENARIO_PARAMS = {"kp": "kp", "ki": "ki", "p_drop": "p_drop", "delay_max": "delay_max",
                   "delay_law": "delay_law"}
METRICS = ("J", "IAE", "ISE", "ITAE", "ISCO", "overshoot_pct", "rise_time", "settling_time")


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


def link_stats(name: str, counts: Sequence[LinkCounts], max_delay_steps: int) -> LinkStats:
    """One link's counts over all chunks of a simulation."""
    def cat(field: str) -> np.ndarray:
        return np.concatenate([getattr(c, field) for c in counts])

    hist = np.zeros(max_delay_steps + 1, dtype=np.int64)
    for c in counts:
        n = min(hist.size, c.delay_counts.size)
        hist[:n] += c.delay_counts[:n]
    return LinkStats(name, counts[0].stages, cat("sent"), cat("dropped"), cat("discarded"),
                     cat("received"), cat("in_flight"), hist, counts[0].base_step)


@dataclass(frozen=True)
class Summary:
    runs: int
    kp: float | None
    ki: float | None
    J_mean: float
    J_std: float
    J_ci95: tuple[float, float]
    means: dict[str, float]
    links: dict[str, dict[str, float]]
    scenario: dict[str, Any]
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"J_mean": self.J_mean, "J_std": self.J_std,
                               "J_ci95": list(self.J_ci95), "runs": self.runs,
                               "kp": self.kp, "ki": self.ki}
        out.update({f"{k}_mean": v for k, v in self.means.items()})
        out["links"] = self.links
        out.update(self.scenario)
        out["seconds"] = self.seconds
        return out


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Named arrays of a simulation. ``signals[name]`` has shape (kept runs, ticks); the
    per-run figures (``J``, ``IAE``, ..., ``overshoot_pct``) have shape (runs,)."""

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

    def warnings(self) -> list[str]:
        """Packets a finite queue or frame lost (a block's ``overflow`` output), if any."""
        return [f"{name}: {n} packet(s) lost to a full queue or frame over {self.runs} run(s); "
                "raise its size parameter (e.g. queue_size, out_width)"
                for name, n in self.overflow.items() if n]

    @property
    def runs(self) -> int:
        return len(self.seeds)

    @property
    def J(self) -> np.ndarray:
        return self.per_run["J"]

    def __getattr__(self, name: str) -> Any:
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name][0]
        raise AttributeError(name)

    def summary(self) -> Summary:
        j = self.J
        n = j.size
        mean = float(np.mean(j))
        std = float(np.std(j, ddof=1)) if n > 1 else (0.0 if np.isfinite(mean) else math.nan)
        half = 1.96 * std / math.sqrt(n) if n > 1 else math.nan
        means = {k: float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
                 for k, v in self.per_run.items() if k != "J"}
        return Summary(n, self.scenario.get("kp"), self.scenario.get("ki"), mean, std,
                       (mean - half, mean + half), means,
                       {k: v.mean() for k, v in self.links.items()},
                       {k: v for k, v in self.scenario.items() if k not in ("kp", "ki")},
                       self.seconds)


def load(diagram: str | DiagramSpec | None = None) -> DiagramSpec:
    if isinstance(diagram, DiagramSpec):
        return diagram
    return load_diagram_spec(diagram or PAPER_LOOP)


def simulate(diagram: str | DiagramSpec | None = None, *, kp: float | None = None,
             ki: float | None = None, p_drop: float | None = None,
             delay_max: float | None = None, delay_law: str | None = None,
             horizon: float | None = None, runs: int = 1, seed: int = 0,
             sets: Mapping[str, Any] | None = None, network: bool = True,
             engine: str | None = None, base_step: float | None = None, keep: int = 1,
             chunk: int = 1000, progress: Callable[[int, int], None] | None = None
             ) -> SimulationResult:
    """Run ``runs`` realisations of a diagram and return named arrays and statistics."""
    if runs < 1:
        raise ParameterError("runs must be at least 1")
    if engine is None:
        engine = "batch" if runs > 1 else "interpreted"
    if engine not in ("interpreted", "batch"):
        raise ParameterError(f"engine must be 'interpreted' or 'batch', not {engine!r}")
    spec = load(diagram)
    overrides: dict[str, Any] = dict(sets or {})
    given = {"kp": kp, "ki": ki, "p_drop": p_drop, "delay_max": delay_max,
             "delay_law": delay_law}
    names = dict(spec.parameters)
    for key, value in given.items():
        if value is None:
            continue
        pname = SCENARIO_PARAMS[key]
        if pname not in names:
            raise ParameterError(f"diagram '{spec.name}' has no parameter '{pname}' "
                                 f"(needed by {key})")
        overrides[pname] = value
    d = build(spec, overrides, network=network, engine=engine, base_step=base_step,
              horizon=horizon)
    seeds = derive_seeds(seed, runs)
    started = time.perf_counter()
    per: dict[str, list[np.ndarray]] = {k: [] for k in METRICS}
    counts_all: dict[str, list[LinkCounts]] = {k: [] for k in d.probes}
    kept_signals: dict[str, np.ndarray] = {}
    kept_traces: dict[str, PacketTrace] = {}
    done = 0
    overflow: dict[str, int] = {}
    for lo in range(0, runs, chunk):
        part = seeds[lo:lo + chunk]
        offset = done

        def chunk_progress(k: int, ticks: int, offset: int = offset, n: int = len(part)) -> None:
            if progress is not None:
                progress(offset * ticks + k * n, runs * ticks)

        full = ("y",) if any(n == "y" for n, _, _ in d.log) else ()
        raw = run(d, part, keep=keep if lo == 0 else 0, full=full,
                  progress=chunk_progress if progress else None)
        if lo == 0:
            kept_signals = {k: v[:keep] for k, v in raw.logs.items()}
            kept_traces = raw.traces
        for k in ("J", "IAE", "ISE", "ITAE", "ISCO"):  # NaN when the diagram has no cost block
            per[k].append(getattr(raw.cost, k) if raw.cost is not None else
                          np.full(len(part), math.nan))
        y = raw.logs.get("y")
        ms = [step_metrics(raw.t, y[i]) for i in range(len(part))] if y is not None else []
        for k in ("overshoot_pct", "rise_time", "settling_time"):
            per[k].append(np.array([getattr(m, k) for m in ms]) if ms else
                          np.full(len(part), math.nan))
        for name, cnt in raw.counts.items():
            counts_all[name].append(cnt)
        for name, lost in raw.overflow.items():
            overflow[name] = overflow.get(name, 0) + int(lost.sum())
        done += len(part)
    per_run = {k: np.concatenate(v) for k, v in per.items() if v}
    max_delay = int(round(float(d.params.get("delay_max", 1.0)) / d.base_step)) + 1 \
        if isinstance(d.params.get("delay_max"), int | float) else 1000
    links = {name: link_stats(name, cnts, max_delay) for name, cnts in counts_all.items()}
    scenario = {k: d.params.get(v) for k, v in SCENARIO_PARAMS.items() if v in d.params}
    scenario.update({"horizon": d.horizon, "network": network, "engine": engine, "seed": seed,
                     "base_step": d.base_step, "diagram": spec.name})
    return SimulationResult(raw.t, kept_signals, per_run, links, kept_traces, tuple(seeds),
                            scenario, d, time.perf_counter() - started, overflow)
