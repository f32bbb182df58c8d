"""``validate`` and ``chart run|show|schema``."""

from __future__ import annotations

import argparse
import csv
import sys
from typing import Any

from ..chart import render
from ..chart.loader import load_chart, load_chart_node
from ..chart.spec import json_schema_text
from ..chart.yamlio import read_yaml_file
from ..engine.instance import ChartInstance
from ..engine.runner import builtin_inputs, csv_inputs, default_every, run_chart
from ..errors import LoadError, NcsError, ParameterError, printable, shorten
from .common import (
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    _Parser,
    _path,
    _positive,
    _positive_int,
    chart_file,
    examples,
    parse_sets,
)


def _ticks(text: str) -> int:
    """``--ticks``: a whole number from 1 to max_horizon_steps (the bound of one run)."""
    from ..diagram.values import MAX_HORIZON_STEPS
    from ..errors import limit_exceeded

    v = _positive_int(text)
    if v > MAX_HORIZON_STEPS:
        raise argparse.ArgumentTypeError(limit_exceeded(
            "max_horizon_steps", MAX_HORIZON_STEPS, f"{v} ticks asked for"))
    return v


def _validate_one(path: str) -> None:
    """Check one chart or diagram file, read and parsed once; raises NcsError when it is bad."""
    from ..diagram.build import build
    from ..diagram.file import is_diagram_node, load_diagram_node

    root = read_yaml_file(path)
    if is_diagram_node(root):
        d = build(load_diagram_node(root, path))
        links = ", ".join(f"{k}: {len(v)} charts" for k, v in d.links.items())
        print(printable(f"{path}: ok (diagram '{shorten(d.spec.name, 80)}', {len(d.blocks)} "
                        f"blocks, base step {d.base_step:g} s"
                        + (f"; links {links}" if links else "") + ")"))
        return
    model = load_chart_node(root, path)
    for w in model.warnings:
        print(w, file=sys.stderr)
    print(printable(f"{path}: ok (chart '{shorten(model.name, 80)}', {len(model.states)} "
                    f"state(s), {len(model.functions)} function(s))"))


def cmd_validate(args: argparse.Namespace) -> int:
    """Each file is checked on its own: a bad one is reported and the next one checked."""
    bad = 0
    for path in args.files:
        try:
            _validate_one(path)
        except LoadError as exc:
            bad += 1
            for diag in exc.diagnostics:
                print(diag, file=sys.stderr)
        except NcsError as exc:  # a diagram's chart parameters, ...
            bad += 1
            print(printable(f"{path}: {exc}"), file=sys.stderr)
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
    from .outputs import check_not_input, open_out_file

    if args.out:
        check_not_input(args.out, "--out", {"FILE": args.file, "--input": args.input})
    out = open_out_file(args.out) if args.out else sys.stdout  # checked before the run
    writer: csv.DictWriter[str] | None = None
    try:
        for row in run_chart(inst, inputs):
            if args.trace:
                r = row.record
                fired = f" fired {r.fired}" if r.fired else ""
                queues = " queues: " + " ".join(f"{k}={v}" for k, v in r.queues.items()) \
                    if r.queues else ""
                print(f"tick {r.tick} t={r.time:g} {r.state_before or '-'} -> {r.state_after}"
                      f"{fired}: {', '.join(r.actions) or '(nothing)'}{queues}", file=sys.stderr)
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
    from ..diagram.file import is_diagram_file

    if is_diagram_file(args.file) and not args.lowered:  # blocks and wires (diagram/render.py)
        from ..diagram import render as drender
        from ..diagram.build import build
        from ..diagram.file import load_diagram_spec

        d = build(load_diagram_spec(args.file))
        show = drender.diagram_dot if args.dot else drender.diagram_mermaid if args.mermaid \
            else drender.diagram_text
        print("\n".join(printable(line) for line in show(d).split("\n")))
        return EXIT_OK
    model = load_chart(args.file)
    if args.lowered:
        text = _lowered(model)
    elif args.dot:
        text = render.dot(model)
    elif args.mermaid:
        text = render.mermaid(model)
    else:
        text = render.summary(model)
    print("\n".join(printable(line) for line in text.split("\n")))  # names, descriptions
    for w in model.warnings:
        print(w, file=sys.stderr)
    return EXIT_OK


def _lowered(model: Any) -> str:
    """The tick program the chart is lowered to (ncs_fsm/chart/lower.py), as text."""
    from ..chart import lower

    return lower.format_program(lower.lower(model))


def cmd_chart_schema(args: argparse.Namespace) -> int:
    sys.stdout.write(json_schema_text())
    return EXIT_OK


def cmd_chart_from_trace(args: argparse.Namespace) -> int:
    import os

    from ..chart.trace import read_trace_csv, trace_chart_text
    from .outputs import check_not_input, check_out_file, open_out_file, reason

    check_out_file(args.out, "OUT")
    check_not_input(args.out, "OUT", {"CSV": args.trace})
    packets = read_trace_csv(args.trace)
    name = args.name or os.path.splitext(os.path.basename(args.out))[0]
    text = trace_chart_text(packets, name, args.sample_time, os.path.basename(args.trace))
    from ..chart.loader import load_chart_text

    load_chart_text(text, args.out)  # what is written loads (a located error otherwise)
    try:  # opened once the chart is made: a bad trace leaves no file behind
        with open_out_file(args.out, "OUT") as f:
            f.write(text)
    except OSError as exc:
        raise UsageError(f"OUT {args.out}: cannot write the chart: {reason(exc)}") from None
    lost = sum(p.lost for p in packets)
    print(printable(f"{args.out}: chart '{shorten(name, 80)}' replaying {len(packets)} packets "
                    f"({lost} lost)"))
    return EXIT_OK


def add_commands(sub: Any) -> None:
    v = sub.add_parser("validate", help="check chart files and print every problem found",
                       epilog=examples(
        ("ncs-fsm validate charts/*.yaml", "every shipped chart and diagram"),
        ("ncs-fsm validate my_chart.yaml my_loop.yaml", "your own files")))
    v.add_argument("files", nargs="+", metavar="FILE", type=chart_file,
                   help="chart or diagram files (a relative charts/NAME not found here is the "
                        "shipped one)")
    v.set_defaults(func=cmd_validate)

    chart = sub.add_parser("chart", help="run or show one chart on its own", epilog=examples(
        ("ncs-fsm chart show charts/random_delay.yaml", "states, transitions, data"),
        ("ncs-fsm chart run charts/packet_drop.yaml --ticks 50 --trace", "run it alone"),
        ("ncs-fsm chart schema > chart.schema.json", "JSON Schema for editors")))
    csub = chart.add_subparsers(dest="chart_command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    r = csub.add_parser("run", help="run a chart for N ticks and print its outputs as CSV",
                        epilog=examples(
        ("ncs-fsm chart run charts/packet_drop.yaml --ticks 50 --set p=0.5 --seed 1 --trace",
         ""),
        ("ncs-fsm chart run my_chart.yaml --input inputs.csv --out outputs.csv", ""),
        ("ncs-fsm chart run my_chart.yaml --input events.csv --trace",
         "a CSV column named after an input event gives it (1 = present)")))
    r.add_argument("file", metavar="FILE", type=chart_file,
                   help="chart file (a relative charts/NAME not found here is the shipped one)")
    r.add_argument("--ticks", type=_ticks, default=100,
                   help="ticks to run (at most max_horizon_steps, 1000000)")
    r.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter")
    r.add_argument("--seed", type=int, default=0, help="seed of the chart's random stream")
    r.add_argument("--input", metavar="CSV", type=_path,
                   help="inputs per tick, one row per tick: a column per scalar input, "
                        "NAME.FIELD per packet field, and a column per input event (1 or true: "
                        "present at that tick; 0, false or empty: absent); default: built-in "
                        "source, no events")
    r.add_argument("--every", type=_positive_int, default=None,
                   help="built-in source: ticks between packets (default: 0.1 s of chart time)")
    r.add_argument("--trace", action="store_true",
                   help="print the configuration, what fired and what ran each tick (stderr)")
    r.add_argument("--out", metavar="CSV", type=_path,
                   help="write the outputs here instead of stdout")
    r.set_defaults(func=cmd_chart_run)
    s = csub.add_parser("show", help="states, transitions, data and functions; a diagram",
                        epilog=examples(
        ("ncs-fsm chart show charts/random_delay.yaml", "as text"),
        ("ncs-fsm chart show charts/random_delay.yaml --mermaid", "as a Mermaid state diagram"),
        ("ncs-fsm chart show charts/packet_drop.yaml --dot | dot -Tsvg > pd.svg", "Graphviz"),
        ("ncs-fsm chart show charts/examples/arq_link.yaml --lowered", "the lowered program"),
        ("ncs-fsm chart show charts/paper_loop.yaml", "a diagram's blocks and wires")))
    s.add_argument("file", metavar="FILE", type=chart_file,
                   help="chart file (a relative charts/NAME not found here is the shipped one)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--dot", action="store_true", help="Graphviz source")
    g.add_argument("--mermaid", action="store_true", help="Mermaid state diagram")
    g.add_argument("--lowered", action="store_true",
                   help="the lowered tick program the batch engine executes (for developers)")
    s.set_defaults(func=cmd_chart_show)
    ft = csub.add_parser("from-trace", help="a chart replaying a measured link (a CSV of "
                         "ncs-fsm testbed linktest --trace)", epilog=examples(
        ("ncs-fsm chart from-trace link.csv measured.yaml",
         "link.csv from ncs-fsm testbed linktest --trace link.csv"),
        ("ncs-fsm chart from-trace link.csv measured.yaml --sample-time 0.001",
         "delays on a 1 ms grid")))
    ft.add_argument("trace", metavar="CSV", type=_path, help="seq,lost,delay_s per packet")
    ft.add_argument("out", metavar="OUT", type=_path, help="the chart file to write")
    ft.add_argument("--name", help="the chart's name (default: OUT's stem)")
    ft.add_argument("--sample-time", type=_positive, default=0.01,
                    help="the chart's sample time (s); delays are quantised to it")
    ft.set_defaults(func=cmd_chart_from_trace)
    sc = csub.add_parser("schema", help="print the JSON Schema of chart files",
                         epilog=examples(("ncs-fsm chart schema > chart.schema.json", "")))
    sc.set_defaults(func=cmd_chart_schema)
