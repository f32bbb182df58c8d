"""``validate`` and ``chart run|show|schema``."""

from __future__ import annotations

import argparse
import csv
import sys
from typing import Any

from ..chart import render
from ..chart.loader import load_chart
from ..chart.spec import json_schema_text
from ..engine.instance import ChartInstance
from ..engine.runner import builtin_inputs, csv_inputs, default_every, run_chart
from ..errors import LoadError, ParameterError
from .common import EXIT_OK, EXIT_USAGE, UsageError, _Parser, _positive_int, parse_sets


def cmd_validate(args: argparse.Namespace) -> int:
    from ..diagram.build import build
    from ..diagram.file import is_diagram_file, load_diagram_spec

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


def add_commands(sub: Any) -> None:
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
