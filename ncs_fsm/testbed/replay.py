"""``ncs-fsm testbed replay DIR``: re-simulate a finished real-time run from its files.

A real-time run differs from the offline simulation of its seed only where the network or the
machine made a DATA message arrive late: a late reply is applied one step (or more) later than
it was sent, and the loop computes with the older value meanwhile.  Everything else is
deterministic: both nodes draw from the offline random streams and compute the offline
arithmetic.  So the run is reproduced exactly by the two node diagrams of the split
(:func:`~ncs_fsm.testbed.split.build_node`) stepped side by side offline, in the protocol's
order within a step (master early phase, slave step, master late phase), where every
``udp_in`` takes the message it took in the run, in the step it took it.

What a node took is in its log (:mod:`ncs_fsm.testbed.logfile`): the column ``step.<label>``
of an incoming cross link is, per step, the step in which the message its ``udp_in`` newly
held was sent (-1: none).  A message is identified by its link and that step (a ``udp_out``
sends at most one message per step), and the replay regenerates it from the sender's
re-simulated step.  The scenario (diagram file, overrides, seed, horizon, network, engine and
its digest) is in each ``<node>.status.json`` (``scenario``).

:func:`replay` returns the replayed cost (J to the last bit of the real-time J, whatever the
timing of the run), a check of every logged signal against the replay, and the ideal run of
the same seed over the same steps (every message applied in the step it was sent: the offline
simulation, see ``tests/test_testbed_split.py``) with what separates the two: late packets per
link, late replies, overruns, and the first step where they part.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..engine.random import derive_seeds
from ..errors import NcsError
from .logfile import read_log
from .netblocks import Outgoing
from .nodeconf import NodeScenario
from .run import NODE_NAMES, _cost, check_scenario
from .split import PhasedRunner, SplitPlan, build_node

COST_KEYS = ("J", "IAE", "ISE", "ITAE", "ISCO")


class ReplayError(NcsError, ValueError):
    """A run directory that cannot be replayed; the message names the file (one line)."""


@dataclass(frozen=True)
class RunFiles:
    """What :func:`read_run` found in a run directory."""

    out_dir: str
    scenario: NodeScenario
    plan: SplitPlan
    status: dict[str, dict[str, Any]]  # node name -> status.json
    logs: dict[str, dict[str, np.ndarray]]  # node name -> log columns
    applied: dict[str, dict[int, np.ndarray]]  # node -> link id -> sender step per step


@dataclass(frozen=True)
class LinkReport:
    """One cross link: messages sent, applied, and applied late (what the replay re-applies)."""

    label: str
    src: str
    dst: str
    sent: int
    applied: int  # messages newly held by the udp_in
    late: int  # of those, in a later step than sent
    max_lag: int  # steps, the largest lateness of an applied message


@dataclass
class _Lockstep:
    """The outcome of stepping both node diagrams: costs and logged signals per node."""

    cost: dict[str, dict[str, float]]
    signals: dict[str, dict[str, np.ndarray]]


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """A replayed run (``J_real`` from the nodes' files, ``J_replay`` recomputed, ``J_ideal``
    the offline run of the same seed)."""

    files: RunFiles
    real: dict[str, float]
    replayed: dict[str, float]
    ideal: dict[str, float]
    mismatch: str | None  # first logged signal the replay does not reproduce, or None
    parted_at: int | None  # first step where the real run differs from the ideal one
    links: dict[str, LinkReport]
    counters: dict[str, int]
    steps: dict[str, int] = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        """The replay reproduced every logged signal and the J (within 1e-9)."""
        return self.mismatch is None and _close(self.replayed["J"], self.real["J"])

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` object: ``J_mean`` (the replayed J, as ``simulate --json``), its
        parts, ``J_real``, ``J_ideal``, ``J_gap`` = real - ideal, ``exact``, ``mismatch``,
        ``parted_at``, per link ``links``, the run's ``late_replies``, ``overruns``, ... and
        the scenario."""
        out: dict[str, Any] = {"J_mean": self.replayed["J"]}
        out.update({k: self.replayed[k] for k in COST_KEYS[1:]})
        out.update(J_real=self.real["J"], J_ideal=self.ideal["J"],
                   J_gap=self.real["J"] - self.ideal["J"], exact=self.exact,
                   mismatch=self.mismatch, parted_at=self.parted_at,
                   links={k: asdict(v) for k, v in self.links.items()}, steps=self.steps)
        out.update(self.counters)
        sc = self.files.scenario
        out.update(diagram=sc.diagram, seed=sc.seed, horizon=self.files.plan.horizon,
                   base_step=self.files.plan.base_step, network=sc.network,
                   overrides={k: v for k, v in sc.overrides}, out_dir=self.files.out_dir)
        return out


def _close(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-9


MAX_STATUS_BYTES = 16 * 1024 * 1024  # bytes of a node's status file (limit max_status_bytes)


def _json(path: str) -> dict[str, Any]:
    from ..userfile import read_text

    text = read_text(path, MAX_STATUS_BYTES, "max_status_bytes", "the status file is larger",
                     regular=True)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReplayError(f"{path}:{exc.lineno}: not a status file: {exc.msg}") from None
    except RecursionError:
        raise ReplayError(f"{path}: not a status file: lists or objects nested too deep") \
            from None
    if not isinstance(data, dict):
        raise ReplayError(f"{path}:1: not a status file: expected a JSON object")
    return data


def _scenario(path: str, st: dict[str, Any]) -> NodeScenario:
    rec = st.get("scenario")
    if not isinstance(rec, dict) or not rec:
        raise ReplayError(f"{path}: no 'scenario' recorded (written before testbed replay "
                          "existed); run the experiment again to replay it")
    try:
        sc = NodeScenario(rec["diagram"], tuple((str(k), v) for k, v in rec["overrides"]),
                          bool(rec["network"]), int(rec["seed"]),
                          None if rec["horizon"] is None else float(rec["horizon"]),
                          str(rec["engine"]))
        digest = int(rec["digest"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ReplayError(f"{path}: scenario: malformed ({exc!s})") from None
    if not os.path.exists(sc.diagram or ""):
        raise ReplayError(f"{path}: scenario.diagram: {sc.diagram}: no such file")
    if sc.digest() != digest:
        raise ReplayError(f"{path}: scenario: does not match its digest (the diagram "
                          f"{sc.diagram} or the recorded scenario changed since the run); "
                          "the run cannot be replayed with it")
    return sc


def read_run(out_dir: str) -> RunFiles:
    """Read and check a ``testbed run --out`` directory; ReplayError names what is wrong."""
    if not os.path.isdir(out_dir):
        what = "not a directory" if os.path.exists(out_dir) else "no such directory"
        raise ReplayError(f"{out_dir}: {what}")
    paths = {n: os.path.join(out_dir, f"{n}.status.json") for n in NODE_NAMES}
    status: dict[str, dict[str, Any]] = {}
    for name, path in paths.items():
        if not os.path.exists(path):
            raise ReplayError(f"{out_dir}: not a test-bed run directory (no {name}.status.json)")
        status[name] = _json(path)
    scs = {n: _scenario(paths[n], status[n]) for n in NODE_NAMES}
    if scs["plant"] != scs["controller"]:
        raise ReplayError(f"{paths['controller']}: scenario: differs from the plant node's "
                          "(the files are from two runs)")
    sc = scs["plant"]
    plan = check_scenario(sc)
    logs: dict[str, dict[str, np.ndarray]] = {}
    applied: dict[str, dict[int, np.ndarray]] = {}
    for np_ in (plan.master, plan.slave):
        path = os.path.join(out_dir, f"{np_.name}.csv")
        if not os.path.exists(path):
            raise ReplayError(f"{out_dir}: not a test-bed run directory (no {np_.name}.csv)")
        log = read_log(path)
        steps = status[np_.name].get("steps", -1)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ReplayError(f"{paths[np_.name]}: steps: expected a whole number of steps, "
                              f"got {str(steps)[:40]!r}")
        rows = len(log.get("k", ()))
        if rows != steps:
            raise ReplayError(f"{path}:{rows + 2}: truncated: {rows} steps logged, the status "
                              f"file says {steps}")
        if rows and not np.array_equal(log["k"], np.arange(rows)):
            bad = int(np.flatnonzero(log["k"] != np.arange(rows))[0])
            raise ReplayError(f"{path}:{bad + 2}: step {log['k'][bad]:g} where step {bad} "
                              "was expected")
        applied[np_.name] = {}
        for cl in np_.rx:
            col = log.get(f"step.{cl.label}")
            if col is None:
                raise ReplayError(f"{path}:1: no column step.{cl.label} (a log written "
                                  "before testbed replay existed); run the experiment again")
            applied[np_.name][cl.link_id] = col.astype(np.int64)
        logs[np_.name] = log
    return RunFiles(out_dir, sc, plan, status, logs, applied)


Schedule = Callable[[str, int, int], int]  # (node, link id, step) -> sender step, -1: none


def lockstep(plan: SplitPlan, sc: NodeScenario, steps: dict[str, int],
             schedule: Schedule | None, where: str = "") -> _Lockstep:
    """Step both node diagrams ``steps[node]`` steps in the protocol's order; each ``udp_in``
    newly holds, in step ``k``, the message its link's sender sent in step
    ``schedule(node, link, k)`` (none for -1; a missing message is a ReplayError).  Without a
    schedule every message is held in the step it was sent: the ideal, offline run."""
    over = dict(sc.overrides)
    nds = {n.name: build_node(plan, n.name, over, network=sc.network, engine=sc.engine)
           for n in (plan.master, plan.slave)}
    seed = derive_seeds(sc.seed, 1)[0]
    runs = {n: PhasedRunner(nd, seed) for n, nd in nds.items()}
    rows: dict[str, list[list[float]]] = {n: [] for n in nds}
    sent: dict[tuple[int, int], Outgoing] = {}
    m, s = plan.master.name, plan.slave.name

    def take(node: str) -> None:
        for blk in nds[node].tx.values():
            for o in blk.take():
                sent[(o.link, o.step)] = o

    def apply(node: str, k: int) -> None:
        for link, blk in nds[node].rx.items():
            step = k if schedule is None else schedule(node, link, k)
            o = sent.get((link, step))
            if (schedule is None and o is None) or step < 0:
                continue
            if o is None or not blk.hold(o.step, o.seq, o.tick, o.value):
                label = next(cl.label for cl in nds[node].plan.rx if cl.link_id == link)
                raise ReplayError(f"{where}{node}.csv:{k + 2}: step.{label} = {step}, but the "
                                  f"replay has no new message of step {step} on that link "
                                  "(the log is not of this scenario)")

    def close(node: str) -> None:
        runs[node].close()
        rows[node].append([runs[node].value(sid) for _, sid, _ in nds[node].diagram.log])

    for k in range(max(steps.values(), default=0)):
        if k < steps[m]:
            runs[m].early()
            take(m)
        if k < steps[s]:
            apply(s, k)
            runs[s].early()
            runs[s].late()
            take(s)
            close(s)
        if k < steps[m]:  # the master's udp_in blocks are in its late phase: none has read
            apply(m, k)  # its link yet, whenever in the step the inbox held the message
            runs[m].late()
            close(m)
    cost: dict[str, dict[str, float]] = {}
    signals: dict[str, dict[str, np.ndarray]] = {}
    for n, run in runs.items():
        raw = run.finish()
        cost[n] = {}
        if raw.cost is not None:
            lc = raw.cost.lane(0)
            cost[n] = {k: getattr(lc, k) for k in COST_KEYS}
            cost[n].update(w1=raw.cost.w1, w2=raw.cost.w2)
        names = [name for name, _, _ in nds[n].diagram.log]
        arr = np.array(rows[n], dtype=np.float64).reshape(len(rows[n]), len(names))
        signals[n] = {name: arr[:, i] for i, name in enumerate(names)}
    return _Lockstep(cost, signals)


def _merged(plan: SplitPlan, cost: dict[str, dict[str, Any]]) -> dict[str, float]:
    """J and its parts as :func:`ncs_fsm.testbed.run.merge` computes them."""
    per_run = _cost(plan, {n: {"cost": c} for n, c in cost.items()})
    return {k: float(v[0]) if v.size else math.nan for k, v in per_run.items()}


def _first_difference(a: np.ndarray, b: np.ndarray) -> int | None:
    """The first index where ``a`` and ``b`` differ (NaN equals NaN), or None."""
    bad = np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))
    return int(bad[0]) if bad.size else None


def _mismatch(files: RunFiles, got: _Lockstep) -> str | None:
    for node, sig in got.signals.items():
        for name, col in sig.items():
            real = files.logs[node].get(name)
            if real is None:
                continue
            k = _first_difference(col, real)
            if k is not None:
                path = os.path.join(files.out_dir, f"{node}.csv")
                return (f"{path}:{k + 2}: {name} = {float(real[k])!r} in the run, "
                        f"{float(col[k])!r} replayed")
    return None


def _parted(a: _Lockstep, b: _Lockstep) -> int | None:
    first: int | None = None
    for node, sig in a.signals.items():
        for name, col in sig.items():
            other = b.signals[node][name]
            n = min(col.size, other.size)
            k = _first_difference(col[:n], other[:n])
            if k is not None and (first is None or k < first):
                first = k
    return first


def _links(files: RunFiles) -> dict[str, LinkReport]:
    out = {}
    for cl in files.plan.links:
        col = files.applied[cl.dst_node][cl.link_id]
        k = np.arange(col.size)
        held = col >= 0
        lag = (k - col)[held]
        tx = (files.status[cl.src_node].get("links") or {}).get(cl.label, {})
        out[cl.label] = LinkReport(cl.label, cl.src_node, cl.dst_node, int(tx.get("sent", 0)),
                                   int(held.sum()), int((lag > 0).sum()),
                                   int(lag.max()) if lag.size else 0)
    return out


def replay(out_dir: str) -> ReplayResult:
    """Replay the run in ``out_dir`` (see the module docstring); ReplayError when it cannot."""
    files = read_run(out_dir)
    plan, sc = files.plan, files.scenario
    steps = {n: len(files.logs[n].get("k", ())) for n in NODE_NAMES}

    def recorded(node: str, link: int, k: int) -> int:
        return int(files.applied[node][link][k])

    where = os.path.join(out_dir, "")
    got = lockstep(plan, sc, steps, recorded, where)
    best = lockstep(plan, sc, steps, None)  # over the same steps (a run cut short too)
    counters = {"late_replies": 0, "overruns": 0, "data_timeouts": 0, "missed_pulses": 0}
    for st in files.status.values():
        c = st.get("counters") or {}
        for key in counters:
            counters[key] += int(c.get(key, 0))
    return ReplayResult(files, _merged(plan, {n: files.status[n].get("cost") or {}
                                              for n in NODE_NAMES}),
                        _merged(plan, got.cost), _merged(plan, best.cost),
                        _mismatch(files, got), _parted(got, best), _links(files), counters,
                        steps)
