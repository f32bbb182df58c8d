"""The ``ncs-fsm`` command line. All printing and argv handling lives in this package."""

from __future__ import annotations

import io
import sys
from collections.abc import Sequence

from ..engine.interp import ChartRuntimeError
from ..engine.runner import InputError
from ..errors import LoadError, NcsError, ParameterError
from . import charts, sim, testbed
from .common import (
    EXIT_FAIL,
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    _Parser,
    add_scenario_options,
    json_clean,
    parse_sets,
)

__all__ = ["main", "build_parser", "UsageError", "add_scenario_options", "json_clean",
           "parse_sets"]


def build_parser() -> _Parser:
    p = _Parser(prog="ncs-fsm", description="Networked control over unreliable networks: "
                "Stateflow-like YAML charts, simulation, tuning and a real-time test-bed.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    charts.add_commands(sub)
    sim.add_commands(sub)
    testbed.add_commands(sub)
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
