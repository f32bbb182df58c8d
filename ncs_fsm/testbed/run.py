"""``ncs-fsm testbed run``: both nodes as processes on this machine, then one merged result.

:func:`run_testbed` starts the controller node (slave) and the plant node (master), each as
``python -m ncs_fsm.cli testbed <node> ...`` in its own process: on loopback with four free
ports, or with ``netns=True`` in two network namespaces joined by a veth pair
(:class:`~ncs_fsm.testbed.netns.NetnsPair`; the packets then cross a kernel link between two
hosts).  Both start at once (the master waits for the slave's HELLO, the slave for the first
pulse).  The nodes' stderr goes to ``<node>.stderr`` next to their logs.

Authentication is on by default: without a key of its own (``TestbedConfig.key``) a run makes
a fresh random 32-byte key, and each node gets it through an inherited pipe
(:mod:`ncs_fsm.testbed.supervise`), never on a command line or in the environment.
``TestbedConfig(auth=False)`` runs keyless.

Signals: a SIGINT or SIGTERM to the calling process (main thread) is passed on to both nodes,
which stop, flush and report; the files they wrote are merged as usual, and the result has
status ``interrupted`` and exit code 130 (SIGINT) or 143 (SIGTERM).

:func:`merge` reads the node files back (:mod:`ncs_fsm.testbed.node` describes them): the
signals of each node's log, its partial cost integrals and link-probe traces.  ``J`` is
``w1 * ITAE + w2 * ISCO`` with ITAE from the plant node and ISCO from the controller node --
the operations of :class:`~ncs_fsm.analysis.cost.CostAccumulator`, so a lossless lock-step run
gives the offline J exactly.  The result has the same shape as a one-run
:class:`~ncs_fsm.simulate.SimulationResult` (``t``, ``signals``, ``per_run``, ``links``,
``traces``) plus timing and UDP counters; :func:`write_results` writes the same files and
figures as ``simulate --out`` and ``nodes.mat`` (both node logs).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import step_metrics
from ..blocks.base import SampleTime
from ..blocks.probe import PacketTrace
from ..errors import Diagnostic, LoadError
from ..simulate import LinkStats, link_stats, load
from .logfile import read_log, write_mat
from .netns import NetnsPair
from .node import DEFAULT_PORTS, EXIT_FAIL, LOOPBACK, NodeScenario
from .signals import Forwarder, installed
from .split import SplitPlan, split
from .stallcheck import available_cpus
from .supervise import MAX_KEY, Progress, group_kwargs, key_pipe, wait_nodes

KEY_ENV = "NCS_FSM_KEY"
KEY_LEN = 32  # bytes of a key made for one run
NODE_NAMES = ("plant", "controller")  # the node commands (testbed plant / controller)
_GRACE_S = 30.0
SLOW_STEP_S = 0.01  # for the run's time-out: what a step may take on a slow machine


@dataclass(frozen=True)
class TestbedConfig:
    """How to run the two nodes (see :func:`run_testbed`)."""

    __test__ = False  # not a pytest test class despite the name

    scenario: NodeScenario
    out_dir: str | None = None
    clock: str = "wall"
    key: bytes | None = None  # None: a fresh key for this run (with auth)
    auth: bool = True  # False: keyless (key must be None)
    netns: bool = False
    peer_timeout_s: float = 1.0
    reply_timeout_s: float | None = None
    start_timeout_s: float = 30.0
    fifo: int | None = None  # SCHED_FIFO priority of both nodes
    pin: bool = True  # with 2+ CPUs: plant node on the last CPU, controller node on the first
    spin_s: float | None = None  # busy-wait before each deadline (None: the nodes' default)
    extra_args: tuple[str, ...] = ()  # appended to both node command lines


@dataclass(frozen=True, eq=False)
class TestbedResult:
    """A merged real-time run: signals ``(1, n)``, figures ``(1,)`` like ``simulate``."""

    __test__ = False

    t: np.ndarray
    signals: dict[str, np.ndarray]
    per_run: dict[str, np.ndarray]
    links: dict[str, LinkStats]
    traces: dict[str, PacketTrace]
    nodes: dict[str, dict[str, Any]]  # node name -> its status report
    udp: dict[str, dict[str, Any]]
    scenario: dict[str, Any]
    out_dir: str
    seconds: float
    status: str = "ok"
    exit_code: int = 0
    messages: tuple[str, ...] = field(default_factory=tuple)

    @property
    def J(self) -> np.ndarray:
        return self.per_run["J"]

    @property
    def master(self) -> dict[str, Any]:
        return next(v for v in self.nodes.values() if v.get("role") == "master")

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` object: J and its parts, ``overruns`` (both nodes), the master's
        ``late_replies`` and timing (``lateness_*_ms``, ``tet_*_ms``, ``wait_*_ms``), per link
        of network charts the packet counts of ``simulate``, per UDP link ``udp`` counts
        (sent, received, late = used one tick late, lost), rejected datagrams per node (total,
        and by reason where not zero), ``auth`` and each node's own report."""
        out: dict[str, Any] = {"status": self.status, "exit_code": self.exit_code}
        out["J_mean"] = float(self.J[0]) if self.J.size else math.nan
        out.update({k: float(v[0]) if v.size else math.nan for k, v in self.per_run.items()
                    if k != "J"})
        mt = self.master.get("timing", {})
        out["overruns"] = int(sum(v.get("counters", {}).get("overruns", 0)
                                  for v in self.nodes.values()))
        out["late_replies"] = int(self.master.get("counters", {}).get("late_replies", 0))
        for key in ("lateness", "tet", "wait"):
            for s in ("median", "p99", "max"):
                out[f"{key}_{s}_ms"] = mt.get(f"{key}_{s}_ms", math.nan)
        out["links"] = {k: v.mean() for k, v in self.links.items()}
        out["udp"] = self.udp
        out["rejected"] = {k: v.get("rejected", {}).get("total", 0) for k, v in self.nodes.items()}
        out["rejected_reasons"] = {k: {r: n for r, n in (v.get("rejected") or {}).items()
                                       if r != "total" and n}
                                   for k, v in self.nodes.items()}
        out["nodes"] = {k: {f: v.get(f) for f in ("role", "status", "exit_code", "message",
                                                   "steps", "timing", "counters")}
                        for k, v in self.nodes.items()}
        out.update(self.scenario)
        out["seconds"] = self.seconds
        out["messages"] = list(self.messages)
        return out


def read_key(path: str | None) -> bytes | None:
    """The HMAC key from ``path`` (hex text or raw bytes), else from ``$NCS_FSM_KEY`` (hex)."""
    if path:
        from ..userfile import read_bytes

        try:  # bounded and unblocking: /dev/zero and a FIFO are not keys
            raw = read_bytes(path, 2 * MAX_KEY + 2, "max_key_bytes",
                             f"longer than a key of {MAX_KEY} bytes (in hex)")
        except LoadError as exc:
            raise ValueError(str(exc)) from None
        text = raw.strip()
        try:
            key = bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            key = raw
    elif os.environ.get(KEY_ENV):
        try:
            key = bytes.fromhex(os.environ[KEY_ENV].strip())
        except ValueError:
            raise ValueError(f"${KEY_ENV} must be hex") from None
    else:
        return None
    if not 16 <= len(key) <= MAX_KEY:
        raise ValueError(f"the HMAC key must be 16 to {MAX_KEY} bytes, got {len(key)}")
    return key


def free_ports(n: int, host: str = LOOPBACK) -> list[int]:
    """``n`` distinct free UDP ports on ``host`` (bound together, then released)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def scenario_args(sc: NodeScenario) -> list[str]:
    args = [sc.diagram] if sc.diagram else []
    for k, v in sc.overrides:
        args += ["--set", f"{k}={v}"]
    args += ["--seed", str(sc.seed)]
    if sc.horizon is not None:
        args += ["--horizon", repr(float(sc.horizon))]
    if not sc.network:
        args.append("--no-network")
    return args


def _env() -> dict[str, str]:
    """The nodes' environment: ours, with this package importable and without a key."""
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    env.pop(KEY_ENV, None)
    return env


def run_key(cfg: TestbedConfig) -> bytes | None:
    """The key of a run: the configured one, a fresh one (auth, no key), or None (keyless)."""
    if not cfg.auth:
        if cfg.key is not None:
            raise ValueError("a key was given for a run without authentication")
        return None
    return cfg.key if cfg.key is not None else os.urandom(KEY_LEN)


def node_argv(node: str, cfg: TestbedConfig, out_dir: str, addrs: dict[str, str],
              ready: str | None = None) -> list[str]:
    argv = [sys.executable, "-m", "ncs_fsm.cli", "testbed", node,
            *scenario_args(cfg.scenario), "--out", out_dir, "--clock", cfg.clock,
            "--peer-timeout", repr(cfg.peer_timeout_s),
            "--start-timeout", repr(cfg.start_timeout_s)]
    for opt in ("data", "sync", "peer-data", "peer-sync"):
        argv += [f"--{opt}", addrs[opt]]
    if cfg.reply_timeout_s is not None and node == "plant":
        argv += ["--reply-timeout", repr(cfg.reply_timeout_s)]
    if ready:
        argv += ["--ready-file", ready]
    if cfg.fifo is not None:
        argv += ["--fifo", str(cfg.fifo)]
    if cfg.spin_s is not None:
        argv += ["--spin", repr(cfg.spin_s)]
    cpus = available_cpus()
    if cfg.pin and len(cpus) >= 2:  # the two nodes never compete for one CPU; measured side
        # by side with unpinned runs by bench/realtime.py
        argv += ["--cpu", str(cpus[-1] if node == "plant" else cpus[0])]
    return argv + list(cfg.extra_args)


def _addrs(me: tuple[str, int, int], peer: tuple[str, int, int]) -> dict[str, str]:
    return {"data": f"{me[0]}:{me[1]}", "sync": f"{me[0]}:{me[2]}",
            "peer-data": f"{peer[0]}:{peer[1]}", "peer-sync": f"{peer[0]}:{peer[2]}"}


def check_scenario(sc: NodeScenario) -> SplitPlan:
    """Load and split the scenario's diagram (LoadError/ParameterError when it is bad,
    including nodes not named ``plant`` and ``controller``: the node commands)."""
    spec = load(sc.diagram)
    plan = split(spec, dict(sc.overrides), network=sc.network, horizon=sc.horizon)
    for name, _, line in spec.nodes:
        if name not in NODE_NAMES:
            raise LoadError([Diagnostic(spec.file, line, f"nodes.{name}", "the test-bed runs "
                                        "its nodes as `testbed plant` and `testbed "
                                        "controller`: name the two nodes 'plant' (the master, "
                                        "with the clock) and 'controller'")])
    return plan


def run_testbed(cfg: TestbedConfig, progress: Progress | None = None,
                plan: SplitPlan | None = None) -> TestbedResult:
    """Run both nodes as processes, wait for them, merge (see the module docstring).

    ``progress(steps_done, steps_total)`` is called about twice a second while the nodes run;
    ``plan`` is :func:`check_scenario` of ``cfg.scenario`` if the caller has it already.
    Raises LoadError/ParameterError for a bad scenario (checked here before starting),
    ValueError for a key given with ``auth=False``, and
    :class:`~ncs_fsm.testbed.netns.NetnsUnavailable` when ``netns`` cannot be used.
    """
    plan = plan or check_scenario(cfg.scenario)
    key = run_key(cfg)
    names = (plan.master.name, plan.slave.name)
    tmp = None
    out_dir = cfg.out_dir
    if out_dir is None:
        tmp = out_dir = tempfile.mkdtemp(prefix="ncs_testbed_")
    os.makedirs(out_dir, exist_ok=True)
    for n in names:
        for ext in ("csv", "status.json", "trace.npz", "ready"):
            with contextlib.suppress(FileNotFoundError):
                os.remove(os.path.join(out_dir, f"{n}.{ext}"))
    started = time.perf_counter()
    fwd = Forwarder()
    try:
        with installed(fwd):
            run = _run_netns if cfg.netns else _run_local
            codes, errs = run(cfg, plan, out_dir, key, fwd, progress)
            res = merge(out_dir, plan, cfg, time.perf_counter() - started, codes, errs)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    scen = dict(res.scenario, auth="none" if key is None else "hmac-sha256",
                key=None if key is None else "given" if cfg.key is not None else "per-run")
    res = replace(res, scenario=scen)
    if fwd.exit_code is not None:
        name = "SIGTERM" if fwd.exit_code == 143 else "SIGINT" if fwd.exit_code == 130 else \
            f"signal {fwd.signum}"
        why = (f"testbed run: {name} received and passed on to both nodes; the result holds "
               f"the {res.t.size} steps both nodes logged")
        res = replace(res, status="interrupted", exit_code=fwd.exit_code,
                      messages=(why, *res.messages))
    return res


def _timeout(cfg: TestbedConfig, plan: SplitPlan) -> float:
    """How long the nodes may take: 1.5 times the longer of the horizon and 10 ms per step
    (an unpaced run on a slow machine), plus the start time-out and a grace period."""
    run_s = max(plan.horizon, plan_ticks(plan) * SLOW_STEP_S)
    return run_s * 1.5 + cfg.start_timeout_s + _GRACE_S


def _start(procs: dict[str, subprocess.Popen[bytes]], order: list[tuple[str, list[str]]],
           key: bytes | None, fwd: Forwarder, errs: dict[str, str],
           popen: Any) -> None:
    """Start the nodes in ``order`` in one new process group (none after a signal)."""
    pgid: int | None = None
    for name, argv0 in order:
        if fwd.signum is not None:
            errs[name] = "not started: testbed run was interrupted"
            continue
        with key_pipe(key) as fd:
            argv = argv0 + (["--key-fd", str(fd)] if fd is not None else [])
            procs[name] = popen(name, argv, pass_fds=() if fd is None else (fd,),
                                **group_kwargs(pgid))
        if pgid is None:
            pgid = procs[name].pid
            fwd.attach(pgid)


def _codes(procs: dict[str, subprocess.Popen[bytes]], names: tuple[str, ...], cfg: TestbedConfig,
           plan: SplitPlan, out_dir: str, fwd: Forwarder,
           progress: Progress | None) -> dict[str, int]:
    log = os.path.join(out_dir, f"{plan.master.name}.csv")
    codes = wait_nodes(procs, _timeout(cfg, plan), fwd, progress, log, plan_ticks(plan))
    for n in names:
        codes.setdefault(n, fwd.exit_code or EXIT_FAIL)
    return codes


def plan_ticks(plan: SplitPlan) -> int:
    """The number of steps of a run of ``plan``."""
    return int(round(plan.horizon / plan.base_step))


def _run_local(cfg: TestbedConfig, plan: SplitPlan, out_dir: str, key: bytes | None,
               fwd: Forwarder, progress: Progress | None
               ) -> tuple[dict[str, int], dict[str, str]]:
    m, s = plan.master.name, plan.slave.name
    pm = free_ports(4)
    me = (LOOPBACK, pm[0], pm[1])
    peer = (LOOPBACK, pm[2], pm[3])
    env = _env()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    errs: dict[str, str] = {}
    files = {n: open(os.path.join(out_dir, f"{n}.stderr"), "wb") for n in (m, s)}  # noqa: SIM115

    def popen(name: str, argv: list[str], **kw: Any) -> subprocess.Popen[bytes]:
        return subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=files[name], **kw)

    try:
        # Both at once: the master waits for the slave's HELLO, the slave for the first pulse.
        _start(procs, [(s, node_argv(s, cfg, out_dir, _addrs(peer, me))),
                       (m, node_argv(m, cfg, out_dir, _addrs(me, peer)))], key, fwd, errs, popen)
        codes = _codes(procs, (m, s), cfg, plan, out_dir, fwd, progress)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for fh in files.values():
            fh.close()
    for n in (m, s):
        errs.setdefault(n, _tail(Path(out_dir, f"{n}.stderr").read_text(errors="replace")))
    return codes, errs


def _run_netns(cfg: TestbedConfig, plan: SplitPlan, out_dir: str, key: bytes | None,
               fwd: Forwarder, progress: Progress | None
               ) -> tuple[dict[str, int], dict[str, str]]:
    m, s = plan.master.name, plan.slave.name
    env = _env()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    errs: dict[str, str] = {}
    files = {n: open(os.path.join(out_dir, f"{n}.stderr"), "wb") for n in (m, s)}  # noqa: SIM115
    try:
        with NetnsPair() as pair:
            a = (pair.addr_a, *DEFAULT_PORTS["plant"])
            b = (pair.addr_b, *DEFAULT_PORTS["controller"])
            side = {s: "b", m: "a"}

            def popen(name: str, argv: list[str], **kw: Any) -> subprocess.Popen[bytes]:
                return pair.popen(side[name], argv, env=env, stderr=files[name], **kw)

            _start(procs, [(s, node_argv(s, cfg, out_dir, _addrs(b, a))),
                           (m, node_argv(m, cfg, out_dir, _addrs(a, b)))], key, fwd, errs,
                   popen)
            codes = _codes(procs, (m, s), cfg, plan, out_dir, fwd, progress)
    finally:
        for fh in files.values():
            fh.close()
    for n in (m, s):
        errs.setdefault(n, _tail(Path(out_dir, f"{n}.stderr").read_text(errors="replace")))
    return codes, errs


def _tail(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def _load_status(out_dir: str, node: str) -> dict[str, Any] | None:
    path = os.path.join(out_dir, f"{node}.status.json")
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as fh:
        data: dict[str, Any] = json.load(fh)
    return data


def merge(out_dir: str, plan: SplitPlan, cfg: TestbedConfig | None = None,
          seconds: float = 0.0, codes: dict[str, int] | None = None,
          errs: dict[str, str] | None = None) -> TestbedResult:
    """Merge the files the two nodes wrote to ``out_dir`` into one :class:`TestbedResult`."""
    codes, errs = codes or {}, errs or {}
    h = plan.base_step
    nodes: dict[str, dict[str, Any]] = {}
    logs: dict[str, dict[str, np.ndarray]] = {}
    messages: list[str] = []
    status, exit_code = "ok", 0
    for np_ in (plan.master, plan.slave):
        st = _load_status(out_dir, np_.name)
        code = codes.get(np_.name, 0 if st is None else int(st["exit_code"]))
        if st is None:
            st = {"node": np_.name, "role": "master" if np_.master else "slave",
                  "status": "crashed", "exit_code": code, "steps": 0,
                  "message": f"{np_.name}: exited with code {code} without a status file"
                             + (f" ({errs[np_.name]})" if errs.get(np_.name) else "")}
        nodes[np_.name] = st
        if st["status"] != "ok" or code != 0:
            messages.append(str(st.get("message", "")))
            if exit_code == 0:
                status, exit_code = str(st["status"]), code or EXIT_FAIL
        csv_path = os.path.join(out_dir, f"{np_.name}.csv")
        logs[np_.name] = read_log(csv_path) if os.path.exists(csv_path) else {}
    n = min((len(lg.get("k", ())) for lg in logs.values()), default=0)
    t = np.arange(n) * h
    signals: dict[str, np.ndarray] = {}
    for np_ in (plan.master, plan.slave):
        for name in np_.log:
            col = logs[np_.name].get(name)
            if col is not None:
                signals[name] = col[None, :n]
    ordered = {k: signals[k] for k in plan.log_names if k in signals}
    per_run = _cost(plan, nodes)
    y = ordered.get("y")
    if y is not None and n:
        sm = step_metrics(t, y[0])
        for k in ("overshoot_pct", "rise_time", "settling_time"):
            per_run[k] = np.array([getattr(sm, k)])
    traces: dict[str, PacketTrace] = {}
    for np_ in (plan.master, plan.slave):
        path = os.path.join(out_dir, f"{np_.name}.trace.npz")
        info = nodes[np_.name].get("traces") or {}
        if info and os.path.exists(path):
            with np.load(path) as z:
                for link, rest in info.items():
                    traces[link] = _trace(link, rest, z)
    dmax = plan.params.get("delay_max")
    max_delay = int(round(float(dmax) / h)) + 1 if isinstance(dmax, int | float) else 1000
    links = {k: link_stats(k, [tr.counts(max_delay)], max_delay) for k, tr in traces.items()}
    udp = _udp(plan, nodes)
    scen = {"seed": cfg.scenario.seed if cfg else None, "horizon": plan.horizon,
            "base_step": h, "network": cfg.scenario.network if cfg else None,
            "clock": cfg.clock if cfg else None, "netns": cfg.netns if cfg else None,
            "diagram": plan.spec.name}
    scen.update({k: plan.params.get(k) for k in ("kp", "ki", "p_drop", "delay_max",
                                                 "delay_law") if k in plan.params})
    return TestbedResult(t, ordered, per_run, links, traces, nodes, udp, scen, out_dir,
                         seconds, status, exit_code, tuple(messages))


def _trace(link: str, rest: dict[str, Any], z: Any) -> PacketTrace:
    """Rebuild a PacketTrace from its JSON fields and its arrays in the .npz."""
    kw: dict[str, Any] = {}
    for f in fields(PacketTrace):
        key = f"{link}.{f.name}"
        if key in z.files:
            kw[f.name] = z[key]
        elif f.name in rest:
            v = rest[f.name]
            kw[f.name] = SampleTime(**v) if isinstance(v, dict) else \
                tuple(v) if isinstance(v, list) else v
    return PacketTrace(**kw)


def _cost(plan: SplitPlan, nodes: dict[str, dict[str, Any]]) -> dict[str, np.ndarray]:
    src: dict[str, float] = {}
    w1 = w2 = math.nan
    for np_ in (plan.master, plan.slave):
        c = nodes[np_.name].get("cost") or {}
        for metric in np_.cost_metrics:
            if metric in c:
                src[metric] = float(c[metric])
        if c:
            w1, w2 = float(c["w1"]), float(c["w2"])
    if not src:
        return {"J": np.array([])}
    out = {k: np.array([src.get(k, math.nan)]) for k in ("IAE", "ISE", "ITAE", "ISCO")}
    # The operations of CostAccumulator.result(): J = w1 * itae + w2 * isco.
    out["J"] = np.array([w1 * src.get("ITAE", math.nan) + w2 * src.get("ISCO", math.nan)])
    return {"J": out.pop("J"), **out}


def _udp(plan: SplitPlan, nodes: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for cl in plan.links:
        tx = (nodes[cl.src_node].get("links") or {}).get(cl.label, {})
        rx = (nodes[cl.dst_node].get("links") or {}).get(cl.label, {})
        sent, got = int(tx.get("sent", 0)), int(rx.get("received", 0))
        out[cl.label] = {"from": cl.src_node, "to": cl.dst_node, "sent": sent,
                         "received": got, "late": int(rx.get("late", 0)),
                         "lost": max(0, sent - got)}
    return out


def write_results(res: TestbedResult, out_dir: str, reference: float | None = None,
                  title: str = "") -> list[str]:
    """The files and figures of ``simulate --out`` plus ``nodes.mat`` (both node logs)."""
    from ..analysis.export import write_outputs
    from ..analysis.plots import all_figures

    meta = res.as_dict()
    meta = {k: v for k, v in meta.items() if not isinstance(v, dict | list)}
    per_run = {k: v for k, v in res.per_run.items() if v.size}
    paths = write_outputs(out_dir, res.t, res.signals, res.traces,
                          per_run or {"J": np.array([math.nan])}, meta)
    tables = {}
    for name in res.nodes:
        p = os.path.join(res.out_dir, f"{name}.csv")
        if os.path.exists(p):
            tables[name] = read_log(p)
    paths.append(write_mat(os.path.join(out_dir, "nodes.mat"), tables, meta))
    j = res.J if res.J.size else np.array([math.nan])
    paths += all_figures(out_dir, res.t, res.signals, res.traces, j, reference, title=title)
    return paths
