"""``simulate`` and ``tune``.

Both check ``--out`` before any work (:mod:`.outputs`), show progress on stderr
(:mod:`.progress`), print their result first and write the files after it, so a late write
failure loses no result (exit code 1 then, with one line naming the file).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from .backend import add_backend_options, backend_of, open_backend
from .common import (
    EXIT_OK,
    UsageError,
    _positive,
    _positive_int,
    _scenario_kwargs,
    add_scenario_options,
    examples,
    json_clean,
)
from .link_notes import noting_links, split_link
from .outputs import check_out_dir, written
from .progress import ProgressBar, RateProgress


def _gains(kp: Any, ki: Any, sep: str = " ") -> str:
    """``Kp=0.1563 Ki=0.0939``; a diagram without those parameters shows ``-``."""
    def g(v: Any) -> str:
        return f"{v:g}" if isinstance(v, int | float) else "-"

    return f"Kp={g(kp)}{sep}Ki={g(ki)}"


def _why(reason: str) -> str:
    """`` (auto: ...)`` after the engine's name when the default engine chose it."""
    return f" ({reason})" if reason else ""


def _fmt_summary(res: Any) -> str:
    from ..analysis.summary import scenario_text
    from ..analysis.tables import count
    from ..simulate import PAPER_J

    sm = res.stats()
    sc = sm.scenario
    head = (f"{sc['diagram']}: {sm.runs} run(s), {_gains(sm.kp, sm.ki)}, "
            f"horizon {sc['horizon']:g} s, {sc['engine']} engine{_why(res.engine_reason)}, "
            f"seed {sc['seed']}")
    head += "; network (links below)" if sc.get("network") else \
        "; no network (wires instead of links)"
    lines = [head, *scenario_text(sm.overrides, sm.link_params)]
    m = sm.means
    diverged = f"   ({sm.diverged} of {sm.runs} run(s) diverged)" if sm.diverged else ""
    if sm.runs > 1:
        lines.append(f"J = {sm.J_mean:.4f} +- {sm.J_std:.4f} (mean +- std; 95 % CI "
                     f"[{sm.J_ci95[0]:.4f}, {sm.J_ci95[1]:.4f}])   paper J_min {PAPER_J}"
                     + diverged)
    else:
        lines.append(f"J = {sm.J_mean:.4g}   paper J_min {PAPER_J}" + diverged if sm.diverged
                     else f"J = {sm.J_mean:.4f}   paper J_min {PAPER_J}")
    lines.append(f"ITAE {m['ITAE']:.4f}, ISCO {m['ISCO']:.4f}, IAE {m['IAE']:.4f}, "
                 f"ISE {m['ISE']:.4f}")
    lines.append(f"overshoot {m['overshoot_pct']:.2f} %, rise time {m['rise_time']:.3f} s, "
                 f"settling time (2 %) {m['settling_time']:.3f} s" + (" (means)" if sm.runs > 1
                                                                      else ""))
    for name, st in sm.links.items():
        lines.append(f"link {name}: {count(st['sent'])} sent, {count(st['dropped'])} dropped, "
                     f"{count(st['discarded'])} discarded out of order, "
                     f"{count(st['received'])} received, mean delay {st['delay_mean_s']:.4f} s"
                     + (" (mean per run)" if sm.runs > 1 else ""))
    lines.append(f"({sm.seconds:.2f} s)")
    return "\n".join(lines)


def export_simulation(out_dir: str, res: Any, title: str, meta_extra: dict[str, Any]
                      | None = None) -> list[str]:
    """The files and figures of ``simulate --out`` for a SimulationResult."""
    from ..analysis.export import write_outputs
    from ..analysis.plots import all_figures
    from ..simulate import PAPER_J

    meta = res.stats().as_dict()
    for key in ("links", "link_totals", "link_params", "overrides"):
        meta.pop(key, None)
    meta["overrides"] = ", ".join(f"{k}={v}" for k, v in res.overrides.items())
    meta.update(meta_extra or {})
    paths = write_outputs(out_dir, res.t, res.signals, res.traces, res.per_run, meta,
                          seeds=res.seeds, diverged=res.diverged, envelopes=res.envelopes)
    paths += all_figures(out_dir, res.t, res.signals, res.traces, res.J, PAPER_J, title=title,
                         envelopes=res.envelopes, seeds=res.seeds, diverged=res.diverged)
    return paths


def _add_link_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--link", action="append", metavar="LINK=CHART[,CHART...]",
                   help="replace the chain of charts of link LINK (comma-separated chart files, "
                        "here or shipped: links/gilbert_elliott.yaml,random_delay.yaml); "
                        "repeatable; set their parameters with --set LINK.STAGE.PARAM=VALUE")


def _with_links(args: argparse.Namespace) -> Any:
    """The diagram of ``args``, its links swapped by ``--link`` (the path when none is)."""
    from ..diagram.links import replace_links
    from ..simulate import load

    links: dict[str, str] = {}
    for item in args.link or ():
        parsed = split_link(item)
        if parsed is None:
            raise UsageError(f"--link {item!r}: expected LINK=CHART[,CHART...]")
        name, chain = parsed
        if name in links:
            raise UsageError(f"--link {name}: given twice")
        links[name] = chain
    return replace_links(load(args.diagram), links, "--link") if links else args.diagram


@noting_links
def cmd_simulate(args: argparse.Namespace) -> int:
    from ..simulate import check_simulation, simulate

    kw = _scenario_kwargs(args)
    backend = backend_of(args)
    diagram = _with_links(args)
    kw.update(runs=args.runs, network=not args.no_network, engine=args.engine,
              base_step=args.base_step, chunk=args.chunk)
    check_simulation(diagram, **kw)  # bad input fails here, before a backend starts
    if args.out:
        check_out_dir(args.out)
    with open_backend(backend) as ex, ProgressBar("simulate", args.runs, "runs") as bar:
        res = simulate(diagram, progress=RateProgress(bar), executor=ex, **kw)
    for w in res.warnings():
        print(f"ncs-fsm simulate: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(json_clean({**res.stats().as_dict(),
                                     "engine_reason": res.engine_reason}), allow_nan=False),
              flush=True)
    else:
        print(_fmt_summary(res), flush=True)
    if args.out:
        return _written(args, lambda: export_simulation(
            args.out, res, _gains(res.scenario.get("kp"), res.scenario.get("ki"), ", ")),
            "logs and figures")
    return EXIT_OK


def _written(args: argparse.Namespace, write: Callable[[], object], what: str) -> int:
    """Write ``--out`` (after the result was printed): exit code 1 and one line on failure."""
    return written(args.out, write, what, quiet=args.json)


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


@noting_links
def cmd_tune(args: argparse.Namespace) -> int:
    from ..simulate import load
    from ..tune.ga import MAX_LANDSCAPE, search_realisations, tune
    from ..tune.objective import LaneEvaluator, decided, scenario_from
    from .tune_out import TunePhases, landscape_phase, write_tune

    if args.landscape != 0 and not 2 <= args.landscape <= MAX_LANDSCAPE:
        raise UsageError(f"--landscape {args.landscape}: 0 (no landscape) or 2 to "
                         f"{MAX_LANDSCAPE} grid points per axis (limit max_landscape)")
    kw = _scenario_kwargs(args)
    backend = backend_of(args)
    spec = load(_with_links(args))
    overrides = dict(kw["sets"])
    for key in ("kp", "ki"):
        if kw[key] is not None:
            raise UsageError(f"--{key}: tune searches the gains; give --bounds instead")
    for key in ("p_drop", "delay_max", "delay_law"):
        if kw[key] is not None:
            overrides[key] = kw[key]
    from ..simulate import resolve_engine

    scenario = scenario_from(spec, overrides, engine=resolve_engine(args.engine, 2),
                             network=not args.no_network,
                             horizon=kw["horizon"], chunk=args.chunk)
    built = scenario.build()  # bad overrides and limits fail here, before the search
    land_runs = args.landscape ** 2 * args.landscape_runs if args.out and args.landscape > 1 \
        else 0
    if args.out:
        check_out_dir(args.out)
    with open_backend(backend) as ex:  # a cluster's start-up before the bars and their rates
        scenario, why = decided(scenario, search_realisations(args.pop, args.generations,
                                                              args.runs)
                                + args.validation_runs + land_runs, ex.workers, built)
        phases = TunePhases(args.optimizer, args.generations + (args.optimizer == "de"),
                            args.validation_runs, args.runs)
        try:
            res = tune(scenario, args.bounds, optimizer=args.optimizer, pop_size=args.pop,
                       generations=args.generations, runs=args.runs,
                       validation_runs=args.validation_runs, seed=args.seed,
                       progress=phases.generation, validation_progress=phases.validation_step,
                       search_progress=phases.search_step, executor=ex)
        finally:
            phases.close()
        res.settings["engine_reason"] = why
        out: dict[str, Any] = {**res.as_dict(), "scenario": dict(overrides)}
        land = None
        if args.out and args.landscape > 1:
            land = landscape_phase(lambda s: LaneEvaluator(scenario, s, executor=ex), args, res)
            out["landscape_min"] = float(np.nanmin(land[2]))
            out["landscape_diverged"] = int(land[3])
        _print_tune(args, res, out)
        if args.out:
            return _written(args, lambda: write_tune(args.out, res, out, land, scenario, args,
                                                     ex),
                            "result, history, validation runs and figures")
    return EXIT_OK


def _print_tune(args: argparse.Namespace, res: Any, out: dict[str, Any]) -> None:
    from ..simulate import PAPER_GAINS, PAPER_J

    if res.diverged_candidates or res.validation_diverged:
        print(f"ncs-fsm tune: warning: {res.diverged_candidates} of {res.evaluated_candidates} "
              f"candidates diverged in the search (penalised with J = {res.settings['penalty']:g}"
              f" per diverging run); {res.validation_diverged} of {res.validation_runs} "
              "validation runs diverged", file=sys.stderr)
    if args.json:
        print(json.dumps(json_clean(out), allow_nan=False), flush=True)
    else:
        print(f"tuned with {args.optimizer.upper()}: Kp = {res.kp:.4f}, Ki = {res.ki:.4f}   "
              f"(paper: Kp = {PAPER_GAINS[0]}, Ki = {PAPER_GAINS[1]})")
        if res.validation_runs > 1:
            print(f"E[J] on {res.validation_runs} fresh seeds = {res.J_mean:.4f} +- "
                  f"{res.J_std:.4f} (95 % CI [{res.J_ci95[0]:.4f}, {res.J_ci95[1]:.4f}])   "
                  f"paper J_min {PAPER_J}")
        else:  # one run has no spread and no interval
            print(f"J on 1 fresh seed = {res.J_mean:.4f} (no interval from one run)   "
                  f"paper J_min {PAPER_J}")
        print(f"in-sample minimum (optimistic, on the {args.runs} search seeds) = "
              f"{res.J_in_sample:.4f}")
        print(f"{res.diverged_candidates} of {res.evaluated_candidates} candidates diverged "
              f"(penalised); {res.evaluations} realisations simulated in {res.seconds:.1f} s "
              f"on the {res.settings['engine']} engine{_why(res.settings['engine_reason'])}",
              flush=True)


# The tuner's search options, defined once: ``tune --NAME`` and ``sweep --tune-NAME``.
TUNE_DEFAULTS: dict[str, Any] = {"bounds": "0,0.5,0,0.3", "optimizer": "ga", "runs": 16,
                                 "pop": 24, "generations": 15, "seed": 0}


def add_search_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """``--bounds --optimizer --runs --pop --generations`` (``tune``; its ``--seed`` is the
    scenario's), or with ``prefix="tune-"`` the same as ``--tune-bounds ... --tune-seed`` with
    no default (``sweep`` fills them from a study file, else :data:`TUNE_DEFAULTS`)."""
    def opt(name: str, **kw: Any) -> None:
        dest = (prefix + name).replace("-", "_")
        if prefix and name in TUNE_DEFAULTS:  # shown, though the option's own default is None
            kw["help"] += f" (default: {TUNE_DEFAULTS[name]})"
        p.add_argument(f"--{prefix}{name}", dest=dest,
                       default=None if prefix else TUNE_DEFAULTS.get(name), **kw)

    opt("bounds", type=_bounds, metavar="KP_MIN,KP_MAX,KI_MIN,KI_MAX",
        help="search box of the gains; negative values as they are, e.g. -0.05,0.5,0,0.3")
    opt("optimizer", choices=("ga", "de"),
        help="ga: pymoo's genetic algorithm; de: scipy's differential evolution")
    opt("runs", type=_positive_int, help="M: realisations per candidate, the same seeds for all")
    opt("pop", type=_positive_int, help="population size")
    opt("generations", type=_positive_int, help="generations of the search")
    if prefix:
        p.add_argument("--tune-seed", type=int, default=None,
                       help="seed of the search seeds and of the optimiser, the same at every "
                       "point (default: --seed + 1, so that the search seeds are not the run "
                       "seeds)")


def add_commands(sub: Any) -> None:
    sim = sub.add_parser("simulate", help="simulate the networked loop (the paper scenario "
                                          "by default)", epilog=examples(
        ("ncs-fsm simulate", "the paper loop, one run, from the shipped charts"),
        ("ncs-fsm simulate --runs 1000 --out out/", "Monte Carlo; CSV, .mat and figures"),
        ("ncs-fsm simulate --runs 10000 --workers 2", "on two worker processes"),
        ("ncs-fsm simulate --no-network --json", "wires instead of links, JSON summary"),
        ("ncs-fsm simulate --kp 0.2 --set sc.packet_drop.p=0.3", "other gain, lossier link"),
        ("ncs-fsm simulate my_loop.yaml --horizon 10", "your own diagram"),
        ("ncs-fsm simulate --link sc=links/gilbert_elliott.yaml,random_delay.yaml,"
         "ooo_removal.yaml --set sc.gilbert_elliott.p=0.05", "burst loss on one link")))
    add_scenario_options(sim)
    _add_link_option(sim)
    sim.add_argument("--runs", type=_positive_int, default=1, help="Monte Carlo realisations")
    sim.add_argument("--no-network", action="store_true",
                     help="the same loop with wires instead of links (no drop, delay, reorder)")
    sim.add_argument("--engine", choices=("interpreted", "batch", "compiled"), default=None,
                     help="chart engine (default: interpreted for one run; for --runs > 1 the "
                     "compiled engine when its code is cached or the runs would take the batch "
                     "engine well over the compile time, else batch)")
    sim.add_argument("--chunk", type=_positive_int, default=1000,
                     help="realisations run side by side at most (bounds memory); the result "
                     "does not depend on it")
    add_backend_options(sim, "worker processes (the runs are cut into parts, the same bits "
                        "whatever the number)")
    sim.add_argument("--base-step", type=_positive, default=None,
                     help="base step (s); default: the gcd of the sample times")
    sim.set_defaults(func=cmd_simulate)

    tu = sub.add_parser("tune", help="tune Kp, Ki with a genetic algorithm on E[J]",
                        epilog=examples(
        ("ncs-fsm tune --workers 2 --out out/tune", "GA; convergence and landscape figures"),
        ("ncs-fsm tune --optimizer de --generations 5", "differential evolution instead"),
        ("ncs-fsm tune --bounds -0.05,0.5,0,0.3", "a box reaching below zero")))
    add_scenario_options(tu)
    _add_link_option(tu)
    add_search_options(tu)
    tu.add_argument("--validation-runs", type=_positive_int, default=400,
                    help="fresh seeds to re-evaluate the best gains on")
    add_backend_options(tu, "evaluation processes")
    tu.add_argument("--engine", choices=("interpreted", "batch", "compiled"), default=None,
                    help="chart engine of the evaluations (default: compiled when its code is "
                    "cached or the search would take the batch engine well over the compile "
                    "time, else batch)")
    tu.add_argument("--no-network", action="store_true",
                    help="tune the loop with wires instead of links")
    tu.add_argument("--chunk", type=_positive_int, default=4000,
                    help="lanes simulated side by side at most")
    tu.add_argument("--landscape", type=int, default=21,
                    help="grid points per axis of the E[J] landscape figure (with --out; 0: none)")
    tu.add_argument("--landscape-runs", type=_positive_int, default=8,
                    help="seeds per grid point of the landscape")
    tu.set_defaults(func=cmd_tune)
