"""``ncs-fsm sweep``: E[J] and the other statistics over a grid of diagram or chart parameters.

The options shared with ``simulate`` mean the same (fixed gains with ``--kp``/``--ki`` or
``--set``, ``--link``, ``--horizon``, ...). ``--out`` and ``--cache`` are checked before any work;
progress goes to stderr; the result is printed before the files are written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from .backend import add_backend_options, backend_of
from .common import (
    EXIT_OK,
    _path,
    _positive,
    _positive_int,
    add_scenario_options,
    examples,
    json_clean,
)
from .link_notes import noting_links
from .outputs import check_out_dir, written
from .progress import ProgressBar, rate_text
from .sim import _add_link_option, _why, add_search_options

__all__ = ["add_commands", "cmd_sweep"]


class _SweepProgress:
    """Points done, realisations per second (points per second under ``--tune``: a tuned
    point's search simulates far more than its runs) and an ETA, on one ProgressBar over the
    runs."""

    def __init__(self, bar: ProgressBar, tuned: bool = False):
        self.bar = bar
        self.tuned = tuned
        self.started: float | None = None
        self.first_points = 0

    def __call__(self, runs: int, total: int, points: int, n_points: int) -> None:
        import time

        now = time.perf_counter()
        if self.started is None:
            self.started, self.first_points = now, points  # cached points are not a rate
            if total and total != self.bar.total:
                self.bar.set_total(total)  # the runs to compute: the cached ones are not
        dt = now - self.started
        done, unit = (points - self.first_points, "points") if self.tuned else (runs, "runs")
        rate = rate_text(done / dt if dt > 0 else 0.0, unit)
        self.bar.note(f"{points}/{n_points} points, {rate}")
        self.bar.callback(runs, total) if total else self.bar.update_to(self.bar.total)


def _table(res: Any) -> str:
    from ..analysis.tables import num, text_table

    names = [a.name for a in res.axes]
    links = sorted({k for r in res.rows for k in r["links"]})
    st = res.settings
    tuned = "tune" in st
    head = [*names, *(("Kp", "Ki") if tuned else ()), "E[J]", "95 % CI", "diverged",
            *(f"{k} dropped" for k in links), "lost"]
    rows = []
    for r in res.rows:
        rows.append([*(str(r[n]) for n in names),
                     *((f"{r['kp']:.4f}", f"{r['ki']:.4f}") if tuned else ()), num(r["J_mean"]),
                     f"[{num(r['J_ci95'][0])}, {num(r['J_ci95'][1])}]",
                     f"{r['diverged']}/{r['runs']}",
                     *(num(r["links"][k]["dropped"], 2) if k in r["links"] else "-"
                       for k in links),
                     str(sum(r["lost_packets"].values()))])
    lines = [f"{st['diagram']}: sweep of {len(res.rows)} point(s) x {res.runs} run(s), "
             f"horizon {st['horizon']:g} s, {res.engine or 'no'} engine{_why(res.engine_reason)}; "
             "common random numbers: the "
             f"same {res.runs} run seeds (from seed {res.seed}) at every point",
             f"{res.computed} point(s) computed, {res.cached} read from the cache "
             f"({res.seconds:.1f} s)"]
    if tuned:
        t = st["tune"]
        lines.append(f"gains tuned at every point ({t['optimizer'].upper()}, pop {t['pop_size']}"
                     f", {t['generations']} generations, M = {t['runs']}, seed {t['seed']}); "
                     f"common random numbers: the same {t['runs']} search seeds and optimiser "
                     "seed at every point")
    if st["fixed"]:
        lines.append("fixed: " + ", ".join(f"{k}={v}" for k, v in st["fixed"].items()))
    return "\n".join([*lines, "", text_table(head, rows)])


@noting_links
def cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweep import sweep
    from ..sweep.cache import default_cache_dir
    from .sweep_plan import plan

    backend_of(args)  # one backend, well formed, Dask installed: checked before any work
    pl = plan(args)
    if pl.out:
        check_out_dir(pl.out, pl.out_option)
    cache_dir = None if args.no_cache else (args.cache or default_cache_dir())
    if cache_dir:
        check_out_dir(cache_dir, "--cache")
    runs = pl.kwargs["runs"]
    n_points = math.prod(len(a.values) for a in pl.axes)
    tuned = pl.kwargs.get("tune") is not None
    with ProgressBar("sweep", n_points * runs, "runs") as bar:
        res = sweep(pl.diagram, pl.axes, base_step=args.base_step, workers=args.workers,
                    chunk=args.chunk, cache_dir=cache_dir, progress=_SweepProgress(bar, tuned),
                    scheduler=args.scheduler, dask_workers=args.dask_workers, where=pl.where,
                    **pl.kwargs)
    for w in res.warnings():
        print(f"ncs-fsm sweep: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(json_clean(res.as_dict()), allow_nan=False), flush=True)
    else:
        print(_table(res), flush=True)
    if pl.out:
        from ..sweep.export import write_tables
        from ..sweep.figures import sweep_figures

        out = pl.out

        def write() -> None:
            write_tables(out, res.rows, pl.stem)
            sweep_figures(out, res.axes, res.rows, pl.title, pl.stem)

        return written(out, write, f"{pl.stem}.csv, {pl.stem}.jsonl and figures",
                       quiet=args.json)
    return EXIT_OK


def add_commands(sub: Any) -> None:
    sw = sub.add_parser("sweep", help="E[J] over a grid of diagram or chart parameters",
                        epilog=examples(
        ("ncs-fsm sweep --grid p_drop=0:0.4:9 --grid delay_max=0,0.1,0.2,0.5 --out out/map",
         "the robustness map of the paper loop"),
        ("ncs-fsm sweep --grid sc.packet_drop.p=0,0.2,0.4 --kp 0.2 --ki 0.1 --json",
         "one chart parameter, other gains"),
        ("ncs-fsm sweep --grid p_drop=0:0.5:6 --runs 200 --workers 2", "two processes")))
    add_scenario_options(sw)
    _add_link_option(sw)
    sw.add_argument("--study", metavar="STUDY.yaml", default=None, type=_path,
                    help="a study file (axes, fixed overrides, runs, gains or tune settings, "
                    "links, outputs); options given here win over the file's")
    sw.add_argument("--grid", action="append", metavar="NAME=START:STOP:COUNT|NAME=V1,V2,...",
                    help="a parameter to sweep, named as --set names it (p_drop, "
                    "sc.packet_drop.p); repeatable (the product of the axes, the last varying "
                    "fastest)")
    sw.add_argument("--runs", type=_positive_int, default=None,
                    help="realisations per point, the same seeds at every point (default: 16)")
    add_backend_options(sw, "worker processes (a job is a chunk of a point's runs, or a tuned "
                        "point)")
    sw.add_argument("--chunk", type=_positive_int, default=None,
                    help="realisations per unit of work (default: a whole point)")
    sw.add_argument("--cache", metavar="DIR", default=None, type=_path,
                    help="cache of finished points (default: ~/.cache/ncs_fsm/sweep, or under "
                    "$XDG_CACHE_HOME)")
    sw.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    sw.add_argument("--engine", choices=("interpreted", "batch", "compiled"), default=None,
                    help="chart engine (default: compiled when its code is cached or the "
                    "points to compute would take the batch engine well over the compile time, "
                    "else batch)")
    sw.add_argument("--no-network", action="store_true",
                    help="the same loop with wires instead of links")
    sw.add_argument("--base-step", type=_positive, default=None,
                    help="base step (s); default: the gcd of the sample times")
    sw.add_argument("--tune", action="store_true",
                    help="tune Kp, Ki at every point (the GA of ncs-fsm tune, one job per "
                    "point), then simulate --runs at the tuned gains")
    add_search_options(sw, "tune-")
    sw.set_defaults(func=cmd_sweep, seed=None)
