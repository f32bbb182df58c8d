"""The ``ncs-fsm`` command line. All printing and argv handling lives here."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from collections.abc import Sequence
from typing import NoReturn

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
    bad = 0
    for path in args.files:
        try:
            model = load_chart(path)
        except LoadError as exc:
            bad += 1
            for d in exc.diagnostics:
                print(d, file=sys.stderr)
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
    out = open(args.out, "w", newline="", encoding="utf-8") if args.out else sys.stdout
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
