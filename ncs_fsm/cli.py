"""The ``ncs-fsm`` command line. All printing and argv handling lives here."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from .chart import render
from .chart.loader import load_chart
from .chart.spec import json_schema_text
from .engine.instance import ChartInstance
from .engine.interp import ChartRuntimeError
from .engine.runner import InputError, builtin_inputs, csv_inputs, default_every, run_chart
from .errors import LoadError, NcsError, ParameterError

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """A bad option: one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def parse_sets(items: Sequence[str] | None, option: str = "--set") -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"{option} {item!r}: expected name=value")
        out[name.strip()] = value.strip()
    return out


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


# ------------------------------------------------------------------- commands
def cmd_validate(args: argparse.Namespace) -> int:
    from .diagram.build import build
    from .diagram.file import is_diagram_file, load_diagram_spec

    bad = 0
    for path in args.files:
        try:
            if is_diagram_file(path):
                d = build(load_diagram_spec(path))
                links = ", ".join(f"{k}: {len(v)} charts" for k, v in d.links.items())
                print(f"{path}: ok (diagram '{d.spec.name}', {len(d.blocks)} blocks, base step "
                      f"{d.base_step:g} s" + (f"; links {links}" if links else "") + ")")
                continue
            model = load_chart(path)
        except LoadError as exc:
            bad += 1
            for diag in exc.diagnostics:
                print(diag, file=sys.stderr)
            continue
        except ParameterError as exc:
            bad += 1
            print(f"{path}: {exc}", file=sys.stderr)
            continue
        for w in model.warnings:
            print(w, file=sys.stderr)
        print(f"{path}: ok (chart '{model.name}', {len(model.states)} state(s), "
              f"{len(model.functions)} function(s))")
    return EXIT_USAGE if bad else EXIT_OK


def _instance(args: argparse.Namespace) -> ChartInstance:
    model = load_chart(args.file)
    try:
        return ChartInstance(model, parse_sets(args.set), seed=args.seed)
    except ParameterError as exc:
        raise UsageError(f"--set: {exc}") from None


def cmd_chart_run(args: argparse.Namespace) -> int:
    inst = _instance(args)
    model = inst.compiled.model
    every = args.every or default_every(model)
    inputs = csv_inputs(model, args.input, args.ticks) if args.input else \
        builtin_inputs(model, inst, args.ticks, every)
    out = open(args.out, "w", newline="", encoding="utf-8") if args.out else sys.stdout  # noqa: SIM115
    writer: csv.DictWriter[str] | None = None
    try:
        for row in run_chart(inst, inputs):
            if args.trace:
                r = row.record
                fired = f" fired {r.fired}" if r.fired else ""
                print(f"tick {r.tick} t={r.time:g} {r.state_before or '-'} -> {r.state_after}"
                      f"{fired}: {', '.join(r.actions) or '(nothing)'}", file=sys.stderr)
            flat = row.flat(model.outputs)
            if writer is None:
                writer = csv.DictWriter(out, fieldnames=list(flat))
                writer.writeheader()
            writer.writerow(flat)
    finally:
        if out is not sys.stdout:
            out.close()
    return EXIT_OK


def cmd_chart_show(args: argparse.Namespace) -> int:
    model = load_chart(args.file)
    if args.dot:
        print(render.dot(model))
    elif args.mermaid:
        print(render.mermaid(model))
    else:
        print(render.summary(model))
    for w in model.warnings:
        print(w, file=sys.stderr)
    return EXIT_OK


def cmd_chart_schema(args: argparse.Namespace) -> int:
    sys.stdout.write(json_schema_text())
    return EXIT_OK


class Progress:
    """A one-line progress bar on stderr, shown only once a run has taken over 2 s."""

    def __init__(self, label: str, extra: Callable[[], str] | None = None):
        self.label, self.extra = label, extra
        self.t0 = time.perf_counter()
        self.shown = False
        self.enabled = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or time.perf_counter() - self.t0 < 2.0:
            return
        frac = done / total if total else 1.0
        bar = "#" * int(frac * 30)
        more = f" {self.extra()}" if self.extra else ""
        print(f"\r{self.label} [{bar:<30}] {frac:6.1%}{more}", end="", file=sys.stderr)
        self.shown = True

    def close(self) -> None:
        if self.shown:
            print(file=sys.stderr)


def _scenario_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {"kp": args.kp, "ki": args.ki, "p_drop": args.p_drop, "delay_max": args.delay_max,
            "delay_law": args.delay_law, "horizon": args.horizon, "seed": args.seed,
            "sets": parse_sets(args.set)}


def _fmt_summary(res: Any) -> str:
    from .simulate import PAPER_J

    sm = res.summary()
    sc = sm.scenario
    head = (f"{sc['diagram']}: {sm.runs} run(s), Kp={sm.kp:g} Ki={sm.ki:g}, "
            f"horizon {sc['horizon']:g} s, {sc['engine']} engine")
    if sc.get("network"):
        head += (f"; network p_drop={sc.get('p_drop')}, delay <= {sc.get('delay_max')} s "
                 f"({sc.get('delay_law')})")
    else:
        head += "; no network (wires instead of links)"
    lines = [head]
    m = sm.means
    if sm.runs > 1:
        lines.append(f"J = {sm.J_mean:.4f} +- {sm.J_std:.4f} (mean +- std; 95 % CI "
                     f"[{sm.J_ci95[0]:.4f}, {sm.J_ci95[1]:.4f}])   paper J_min {PAPER_J}")
    else:
        lines.append(f"J = {sm.J_mean:.4f}   paper J_min {PAPER_J}")
    lines.append(f"ITAE {m['ITAE']:.4f}, ISCO {m['ISCO']:.4f}, IAE {m['IAE']:.4f}, "
                 f"ISE {m['ISE']:.4f}")
    lines.append(f"overshoot {m['overshoot_pct']:.2f} %, rise time {m['rise_time']:.3f} s, "
                 f"settling time (2 %) {m['settling_time']:.3f} s" + (" (means)" if sm.runs > 1
                                                                      else ""))
    for name, st in sm.links.items():
        lines.append(f"link {name}: {st['sent']:.1f} sent, {st['dropped']:.1f} dropped, "
                     f"{st['discarded']:.1f} discarded out of order, {st['received']:.1f} "
                     f"received, mean delay {st['delay_mean_s']:.4f} s"
                     + (" (per run)" if sm.runs > 1 else ""))
    lines.append(f"({sm.seconds:.2f} s)")
    return "\n".join(lines)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .analysis.export import write_outputs
    from .analysis.plots import all_figures
    from .simulate import PAPER_J, simulate

    bar = Progress("simulate")
    try:
        res = simulate(args.diagram, runs=args.runs, network=not args.no_network,
                       engine=args.engine, base_step=args.base_step, chunk=args.chunk,
                       progress=bar, **_scenario_kwargs(args))
    finally:
        bar.close()
    if args.out:
        meta = res.summary().as_dict()
        meta.pop("links")
        write_outputs(args.out, res.t, res.signals, res.traces, res.per_run, meta)
        all_figures(args.out, res.t, res.signals, res.traces, res.J, PAPER_J,
                    title=f"Kp={res.scenario['kp']:g}, Ki={res.scenario['ki']:g}")
    if args.json:
        print(json.dumps(json_clean(res.summary().as_dict()), allow_nan=False))
    else:
        print(_fmt_summary(res))
        if args.out:
            print(f"logs and figures written to {args.out}")
    return EXIT_OK


def _bounds(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected KP_MIN,KP_MAX,KI_MIN,KI_MAX, got {text!r}") \
            from None
    if len(v) != 4 or not (v[0] < v[1] and v[2] < v[3]) or not all(map(math.isfinite, v)):
        raise argparse.ArgumentTypeError("expected KP_MIN,KP_MAX,KI_MIN,KI_MAX with min < max, "
                                         f"got {text!r}")
    return (v[0], v[1]), (v[2], v[3])


def cmd_tune(args: argparse.Namespace) -> int:
    import os

    from .analysis import plots
    from .analysis.export import write_outputs
    from .simulate import PAPER_GAINS, PAPER_J, load, simulate
    from .tune.ga import landscape, search_seeds, tune
    from .tune.objective import LaneEvaluator, scenario_from

    kw = _scenario_kwargs(args)
    spec = load(args.diagram)
    overrides = dict(kw["sets"])
    for key in ("p_drop", "delay_max", "delay_law"):
        if kw[key] is not None:
            overrides[key] = kw[key]
    scenario = scenario_from(spec, overrides, engine=args.engine, network=not args.no_network,
                             horizon=kw["horizon"], chunk=args.chunk)

    def make(seeds: list[int]) -> LaneEvaluator:
        return LaneEvaluator(scenario, seeds, workers=args.workers)

    bar = Progress(f"tune ({args.optimizer})")

    def progress(gen: Any) -> None:
        bar.extra = lambda: (f"gen {gen.index + 1}: best {gen.best:.4f} at "
                             f"Kp={gen.best_gains[0]:.4f} Ki={gen.best_gains[1]:.4f}")
        bar(gen.index + 1, args.generations)

    try:
        res = tune(make, args.bounds, optimizer=args.optimizer, pop_size=args.pop,
                   generations=args.generations, runs=args.runs,
                   validation_runs=args.validation_runs, seed=args.seed, progress=progress)
    finally:
        bar.close()
    out = res.as_dict()
    out["scenario"] = dict(overrides)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        hist = res.history
        plots.convergence(os.path.join(args.out, "convergence.png"),
                          np.array([g.best for g in hist]), np.array([g.mean for g in hist]),
                          f"{args.optimizer.upper()}, pop {args.pop}, M = {args.runs} seeds")
        if args.landscape > 1:
            with make(search_seeds(args.seed, min(args.runs, args.landscape_runs))) as ev:
                kp, ki, j = landscape(ev, args.bounds, args.landscape)
            plots.landscape(os.path.join(args.out, "landscape.png"), kp, ki, j,
                            (res.kp, res.ki), PAPER_GAINS,
                            f"E[J] over a {args.landscape}x{args.landscape} grid")
            out["landscape_min"] = float(np.nanmin(j))
        sim = simulate(spec, kp=res.kp, ki=res.ki, runs=1, seed=args.seed, sets=overrides,
                       network=not args.no_network, horizon=kw["horizon"])
        meta = sim.summary().as_dict()
        meta.pop("links")
        write_outputs(args.out, sim.t, sim.signals, sim.traces, sim.per_run, meta)
        plots.all_figures(args.out, sim.t, sim.signals, sim.traces, sim.J, PAPER_J,
                          title=f"tuned Kp={res.kp:.4f}, Ki={res.ki:.4f}")
    if args.json:
        print(json.dumps(json_clean(out), allow_nan=False))
    else:
        print(f"tuned with {args.optimizer.upper()}: Kp = {res.kp:.4f}, Ki = {res.ki:.4f}   "
              f"(paper: Kp = {PAPER_GAINS[0]}, Ki = {PAPER_GAINS[1]})")
        print(f"E[J] on {res.validation_runs} fresh seeds = {res.J_mean:.4f} +- {res.J_std:.4f} "
              f"(95 % CI [{res.J_ci95[0]:.4f}, {res.J_ci95[1]:.4f}])   paper J_min {PAPER_J}")
        print(f"in-sample minimum (optimistic, on the {args.runs} search seeds) = "
              f"{res.J_in_sample:.4f}")
        print(f"{res.evaluations} realisations simulated in {res.seconds:.1f} s")
        if args.out:
            print(f"figures written to {args.out}")
    return EXIT_OK


def json_clean(x: Any) -> Any:
    """Plain JSON: numpy scalars become Python numbers, NaN and infinities become null."""
    if isinstance(x, dict):
        return {str(k): json_clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _probability(text: str) -> float:
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"a probability is between 0 and 1, got {v}")
    return v


def _positive(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


def _nonneg(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {v}")
    return v


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("diagram", nargs="?", default=None, metavar="DIAGRAM",
                   help="diagram file (default: the shipped paper loop)")
    p.add_argument("--kp", type=_number, help="proportional gain (diagram parameter kp)")
    p.add_argument("--ki", type=_number, help="integral gain (diagram parameter ki)")
    p.add_argument("--p-drop", type=_probability, help="packet drop probability, both links")
    p.add_argument("--delay-max", type=_nonneg, help="upper bound of the random delay (s)")
    p.add_argument("--delay-law", choices=("uniform", "exponential", "constant"))
    p.add_argument("--horizon", type=_positive, help="simulated time (s), default 30")
    p.add_argument("--seed", type=int, default=0, help="seed of the realisations")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="diagram parameter (kp=0.2) or block parameter (plant.dead_time=0.5, "
                        "sc.packet_drop.p=0.2); repeatable")
    p.add_argument("--out", metavar="DIR", help="write logs (CSV, .mat) and figures here")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


# ------------------------------------------------------------------- test-bed
def _hostport(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def _testbed_common(args: argparse.Namespace) -> tuple[Any, bytes | None]:
    from .testbed.node import NodeScenario
    from .testbed.run import read_key

    kw = _scenario_kwargs(args)
    scenario = NodeScenario.make(args.diagram, kp=kw["kp"], ki=kw["ki"], p_drop=kw["p_drop"],
                                 delay_max=kw["delay_max"], delay_law=kw["delay_law"],
                                 sets=kw["sets"], network=not args.no_network, seed=kw["seed"],
                                 horizon=kw["horizon"])
    try:
        key = read_key(args.key_file)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--key-file: {exc}") from None
    return scenario, key


def cmd_testbed_node(args: argparse.Namespace) -> int:
    from .testbed.node import default_options, run_node
    from .testbed.run import load_config

    conf: dict[str, Any] = {}
    if args.config:
        try:
            conf = load_config(args.config)
        except (OSError, ValueError) as exc:
            raise UsageError(f"--config: {exc}") from None
    for name in ("key_file", "clock", "peer_timeout", "start_timeout", "reply_timeout",
                 "data_wait", "safe_u", "flush_every", "out", "fifo"):
        if getattr(args, name) is None and name in conf:
            setattr(args, name, conf[name])
    scenario, key = _testbed_common(args)
    opts = default_options(args.node, args.out or ".", key=key, clock=args.clock or "wall",
                           peer_timeout_s=float(args.peer_timeout or 1.0),
                           start_timeout_s=float(args.start_timeout or 20.0),
                           reply_timeout_s=args.reply_timeout, data_wait_s=args.data_wait,
                           safe_u=args.safe_u, flush_every=int(args.flush_every or 1),
                           ready_file=args.ready_file, fifo=args.fifo)
    from dataclasses import replace

    addrs: dict[str, Any] = {}
    for name in ("data", "sync", "peer_data", "peer_sync"):
        val = getattr(args, name) or conf.get(name)
        try:
            if val is not None:
                addrs[name] = val if isinstance(val, tuple) else _hostport(str(val))
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--config {name}: {exc}") from None
    opts = replace(opts, **addrs)
    try:
        rep = run_node(args.node, scenario, opts)
    except OSError as exc:
        print(f"error: {args.node} node: cannot open its sockets: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.json:
        print(json.dumps(json_clean(rep.as_dict()), allow_nan=False))
    else:
        tm = rep.timing
        print(rep.message, file=sys.stdout if rep.exit_code == 0 else sys.stderr)
        print(f"{rep.steps} steps; lateness median/p99/max {tm['lateness_median_ms']:.3f}/"
              f"{tm['lateness_p99_ms']:.3f}/{tm['lateness_max_ms']:.3f} ms, TET "
              f"{tm['tet_median_ms']:.3f}/{tm['tet_p99_ms']:.3f}/{tm['tet_max_ms']:.3f} ms, "
              f"{rep.counters['overruns']} overruns, {rep.rejected['total']} datagrams rejected")
    return rep.exit_code


def cmd_testbed_run(args: argparse.Namespace) -> int:
    from .simulate import PAPER_J
    from .testbed.netns import NetnsError, NetnsUnavailable
    from .testbed.run import TestbedConfig, run_testbed, write_results

    scenario, key = _testbed_common(args)
    cfg = TestbedConfig(scenario, args.out, clock=args.clock, key=key, netns=args.netns,
                        peer_timeout_s=args.peer_timeout, reply_timeout_s=args.reply_timeout,
                        fifo=args.fifo)
    try:
        res = run_testbed(cfg)
    except NetnsUnavailable as exc:
        print(f"error: --netns is not possible here: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except NetnsError as exc:
        print(f"error: --netns: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.out and res.J.size:
        write_results(res, args.out, PAPER_J, title=f"real-time test-bed, "
                      f"Kp={res.scenario.get('kp')}, Ki={res.scenario.get('ki')}")
    d = res.as_dict()
    if args.json:
        print(json.dumps(json_clean(d), allow_nan=False))
    else:
        for m in res.messages:
            print(m, file=sys.stderr)
        if res.J.size:
            print(f"J = {d['J_mean']:.6f} (ITAE {d['ITAE']:.6f}, ISCO {d['ISCO']:.6f}); "
                  f"{res.t.size} steps of {res.scenario['base_step']:g} s")
        print(f"master lateness median/p99/max {d['lateness_median_ms']:.3f}/"
              f"{d['lateness_p99_ms']:.3f}/{d['lateness_max_ms']:.3f} ms, TET "
              f"{d['tet_median_ms']:.3f}/{d['tet_p99_ms']:.3f}/{d['tet_max_ms']:.3f} ms, "
              f"{d['overruns']} overruns, {d['late_replies']} late replies")
        for name, st in d["links"].items():
            print(f"link {name}: {st['sent']:.0f} sent, {st['dropped']:.0f} dropped, "
                  f"{st['discarded']:.0f} discarded, {st['received']:.0f} received")
        for name, u in d["udp"].items():
            print(f"udp {name} ({u['from']} -> {u['to']}): {u['sent']} sent, {u['received']} "
                  f"received, {u['late']} late, {u['lost']} lost")
        if args.out:
            print(f"logs and figures written to {args.out}")
    return res.exit_code


def cmd_testbed_linktest(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from .testbed.linktest import run_linktest
    from .testbed.netns import NetnsError, NetnsPair, NetnsUnavailable, run_linktest_in_netns
    from .testbed.run import read_key

    try:
        key = read_key(args.key_file)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--key-file: {exc}") from None
    try:
        if args.netns:
            with NetnsPair() as pair:
                res = run_linktest_in_netns(pair, args.rate, args.duration, key=key)
        else:
            res = run_linktest(args.rate, args.duration, mode=args.mode, key=key)
    except NetnsUnavailable as exc:
        print(f"error: --netns is not possible here: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except (NetnsError, RuntimeError) as exc:
        print(f"error: link test failed: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.json:
        print(json.dumps(json_clean(asdict(res)), allow_nan=False))
    else:
        print(f"{res.sent} sent at {res.rate_hz:g} Hz for {res.duration_s:g} s: {res.lost} lost "
              f"({res.loss_ratio:.2%}), {res.duplicates} duplicated, {res.reordered} reordered; "
              f"one-way latency median/p99/max {res.latency_median_ms:.3f}/"
              f"{res.latency_p99_ms:.3f}/{res.latency_max_ms:.3f} ms, jitter "
              f"{res.jitter_ms:.3f} ms")
    return EXIT_OK


def _add_testbed(sub: Any) -> None:
    tb = sub.add_parser("testbed", help="real-time test-bed: plant and controller nodes over UDP")
    tsub = tb.add_subparsers(dest="testbed_command", required=True, parser_class=_Parser)
    for node, text in (("plant", "the plant node (master: own clock, sends the pulse)"),
                       ("controller", "the controller node (slave: stepped by the pulse)")):
        p = tsub.add_parser(node, help=text)
        add_scenario_options(p)
        p.set_defaults(func=cmd_testbed_node, node=node)
        p.add_argument("--config", metavar="FILE", help="JSON/YAML file with these options")
        for opt in ("data", "sync", "peer-data", "peer-sync"):
            p.add_argument(f"--{opt}", type=_hostport, metavar="HOST:PORT",
                           help=f"{opt.replace('-', ' ')} socket (default 127.0.0.1, fixed port)")
        p.add_argument("--clock", choices=("wall", "simulated"), default=None)
        p.add_argument("--peer-timeout", type=_positive, help="peer silent this long: stop (1 s)")
        p.add_argument("--start-timeout", type=_positive, help="wait for the peer at start (20 s)")
        p.add_argument("--reply-timeout", type=_positive, help="plant: wait for the reply "
                       "this long after the deadline (half a step)")
        p.add_argument("--data-wait", type=_positive, help="controller: wait for the data of "
                       "a pulse at most this long (half a step)")
        p.add_argument("--safe-u", type=_number, help="plant: input held when the controller "
                       "is lost (default: its last value)")
        p.add_argument("--flush-every", type=_positive_int, help="flush the log every N steps")
        p.add_argument("--ready-file", help=argparse.SUPPRESS)
        p.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                       help="run with SCHED_FIFO priority PRIO (needs root)")
        p.add_argument("--no-network", action="store_true", help="links replaced by wires")
        p.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    r = tsub.add_parser("run", help="run both nodes here, merge the logs, compute J")
    add_scenario_options(r)
    r.add_argument("--no-network", action="store_true", help="links replaced by wires")
    r.add_argument("--netns", action="store_true", help="the nodes in two network namespaces "
                   "joined by a veth pair (needs root)")
    r.add_argument("--clock", choices=("wall", "simulated"), default="wall",
                   help="simulated: no pacing, as fast as the lock-step goes")
    r.add_argument("--peer-timeout", type=_positive, default=1.0)
    r.add_argument("--reply-timeout", type=_positive, default=None)
    r.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    r.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                   help="both nodes with SCHED_FIFO priority PRIO (needs root)")
    r.set_defaults(func=cmd_testbed_run)
    lt = tsub.add_parser("linktest", help="continuous packets: loss, one-way latency, jitter")
    lt.add_argument("--rate", type=_positive, default=100.0, help="packets per second")
    lt.add_argument("--duration", type=_positive, default=5.0, help="seconds")
    lt.add_argument("--mode", choices=("thread", "process"), default="process")
    lt.add_argument("--netns", action="store_true", help="across a veth between namespaces")
    lt.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    lt.add_argument("--json", action="store_true")
    lt.set_defaults(func=cmd_testbed_linktest)


# --------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ncs-fsm", description="Networked control over unreliable networks: "
                "Stateflow-like YAML charts, simulation, tuning and a real-time test-bed.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    v = sub.add_parser("validate", help="check chart files and print every problem found")
    v.add_argument("files", nargs="+", metavar="FILE")
    v.set_defaults(func=cmd_validate)

    chart = sub.add_parser("chart", help="run or show one chart on its own")
    csub = chart.add_subparsers(dest="chart_command", required=True, parser_class=_Parser)
    r = csub.add_parser("run", help="run a chart for N ticks and print its outputs as CSV")
    r.add_argument("file", metavar="FILE")
    r.add_argument("--ticks", type=_positive_int, default=100)
    r.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--input", metavar="CSV", help="inputs per tick (default: built-in source)")
    r.add_argument("--every", type=_positive_int, default=None,
                   help="built-in source: ticks between packets (default: 0.1 s of chart time)")
    r.add_argument("--trace", action="store_true", help="print what fired each tick (stderr)")
    r.add_argument("--out", metavar="CSV", help="write the outputs here instead of stdout")
    r.set_defaults(func=cmd_chart_run)
    s = csub.add_parser("show", help="states, transitions, data and functions; a diagram")
    s.add_argument("file", metavar="FILE")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--dot", action="store_true", help="Graphviz source")
    g.add_argument("--mermaid", action="store_true", help="Mermaid state diagram")
    s.set_defaults(func=cmd_chart_show)
    sc = csub.add_parser("schema", help="print the JSON Schema of chart files")
    sc.set_defaults(func=cmd_chart_schema)

    sim = sub.add_parser("simulate", help="simulate the networked loop (the paper scenario "
                                          "by default)")
    add_scenario_options(sim)
    sim.add_argument("--runs", type=_positive_int, default=1, help="Monte Carlo realisations")
    sim.add_argument("--no-network", action="store_true",
                     help="the same loop with wires instead of links (no drop, delay, reorder)")
    sim.add_argument("--engine", choices=("interpreted", "batch"), default=None,
                     help="chart engine (default: batch for --runs > 1, else interpreted)")
    sim.add_argument("--chunk", type=_positive_int, default=1000,
                     help="realisations run side by side at most (bounds memory)")
    sim.add_argument("--base-step", type=_positive, default=None,
                     help="base step (s); default: the gcd of the sample times")
    sim.set_defaults(func=cmd_simulate)

    tu = sub.add_parser("tune", help="tune Kp, Ki with a genetic algorithm on E[J]")
    add_scenario_options(tu)
    tu.add_argument("--bounds", type=_bounds, default=((0.0, 0.5), (0.0, 0.3)),
                    metavar="KP_MIN,KP_MAX,KI_MIN,KI_MAX", help="search box (default 0,0.5,0,0.3)")
    tu.add_argument("--optimizer", choices=("ga", "de"), default="ga",
                    help="pymoo GA (default) or scipy differential evolution")
    tu.add_argument("--runs", type=_positive_int, default=16,
                    help="M: realisations per candidate, the same seeds for all (default 16)")
    tu.add_argument("--pop", type=_positive_int, default=24, help="population size")
    tu.add_argument("--generations", type=_positive_int, default=15)
    tu.add_argument("--validation-runs", type=_positive_int, default=400,
                    help="fresh seeds to re-evaluate the best gains on (default 400)")
    tu.add_argument("--workers", type=_positive_int, default=1, help="evaluation processes")
    tu.add_argument("--engine", choices=("interpreted", "batch"), default="batch")
    tu.add_argument("--no-network", action="store_true")
    tu.add_argument("--chunk", type=_positive_int, default=4000,
                    help="lanes simulated side by side at most")
    tu.add_argument("--landscape", type=int, default=21,
                    help="grid points per axis of the E[J] landscape figure (with --out; 0: none)")
    tu.add_argument("--landscape-runs", type=_positive_int, default=8,
                    help="seeds per grid point of the landscape")
    tu.set_defaults(func=cmd_tune)
    _add_testbed(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return int(args.func(args))
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except LoadError as exc:
        for d in exc.diagnostics:
            print(d, file=sys.stderr)
        return EXIT_USAGE
    except (InputError, ParameterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ChartRuntimeError as exc:
        print(f"error: chart failed at run time: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except NcsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        sys.stderr = io.StringIO()
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
