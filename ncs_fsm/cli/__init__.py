"""The ``ncs-fsm`` command line. All printing and argv handling lives in this package."""

from __future__ import annotations

import io
import sys
import textwrap
from collections.abc import Sequence

from .. import __version__
from ..engine.interp import ChartRuntimeError
from ..errors import MAX_MESSAGE_CHARS, LoadError, NcsError, printable, shorten
from . import charts, sim, testbed
from . import sweep as sweep_cli
from .common import (
    CHART_PATHS,
    EXIT_FAIL,
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    _Parser,
    add_scenario_options,
    examples,
    expand_file_matches,
    json_clean,
    parse_sets,
)

__all__ = ["main", "build_parser", "UsageError", "add_scenario_options", "json_clean",
           "parse_sets"]


DESCRIPTION = ("Networked control over unreliable networks: Stateflow-like YAML charts, "
               "simulation, tuning and a real-time test-bed. ncs-fsm COMMAND --help lists the "
               "options of a command, with their defaults, and examples.")


def build_parser() -> _Parser:
    p = _Parser(prog="ncs-fsm",
                description="\n\n".join(textwrap.fill(t, 78) for t in (DESCRIPTION, CHART_PATHS)),
                epilog=examples(
                    ("ncs-fsm simulate", "the paper's networked PI loop, one run"),
                    ("ncs-fsm simulate --runs 1000 --out out/", "Monte Carlo, logs and figures"),
                    ("ncs-fsm validate charts/*.yaml", "check chart and diagram files"),
                    ("ncs-fsm tune --workers 2 --out out/tune", "tune Kp, Ki (GA on E[J])"),
                    ("ncs-fsm testbed run --out out/rt", "the two real-time nodes over UDP")))
    p.add_argument("--version", action="version", version=f"ncs-fsm {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND", help="one of:")
    charts.add_commands(sub)
    sim.add_commands(sub)
    sweep_cli.add_commands(sub)
    testbed.add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help and --version (usage errors raise UsageError)
            return int(exc.code or 0)
        expand_file_matches(args)
        return int(args.func(args))
    except UsageError as exc:
        # a value echoed from the command line (a 100 000-character option, an escape sequence,
        # a line break) is shortened and escaped as an NcsError's message is (errors.printable)
        if exc.usage:  # argparse's: the usage line(s) of the (sub)command, then the error
            print(printable(shorten(exc.usage.rstrip("\n"), MAX_MESSAGE_CHARS)),
                  file=sys.stderr)
        print(f"error: {printable(shorten(str(exc), MAX_MESSAGE_CHARS))}", file=sys.stderr)
        return EXIT_USAGE
    except LoadError as exc:
        for d in exc.diagnostics:
            print(d, file=sys.stderr)
        return EXIT_USAGE
    except ChartRuntimeError as exc:
        print(f"error: chart failed at run time: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except NcsError as exc:  # InputError, ParameterError, ...: str() is one escaped line
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        sys.stderr = io.StringIO()
        return EXIT_OK
