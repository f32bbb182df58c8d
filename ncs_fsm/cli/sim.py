"""``simulate`` and ``tune``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from .common import (
    EXIT_OK,
    Progress,
    _positive,
    _positive_int,
    _scenario_kwargs,
    add_scenario_options,
    json_clean,
)


def _fmt_summary(res: Any) -> str:
    from ..simulate import PAPER_J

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
    from ..analysis.export import write_outputs
    from ..analysis.plots import all_figures
    from ..simulate import PAPER_J, simulate

    bar = Progress("simulate")
    try:
        res = simulate(args.diagram, runs=args.runs, network=not args.no_network,
                       engine=args.engine, base_step=args.base_step, chunk=args.chunk,
                       progress=bar, **_scenario_kwargs(args))
    finally:
        bar.close()
    for w in res.warnings():
        print(f"ncs-fsm simulate: warning: {w}", file=sys.stderr)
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

    from ..analysis import plots
    from ..analysis.export import write_outputs
    from ..simulate import PAPER_GAINS, PAPER_J, load, simulate
    from ..tune.ga import landscape, search_seeds, tune
    from ..tune.objective import LaneEvaluator, scenario_from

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


def add_commands(sub: Any) -> None:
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
