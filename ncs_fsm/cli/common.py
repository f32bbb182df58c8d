"""Shared pieces of the command line: the parser class, option types, JSON output, progress."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from ..analysis.export import json_plain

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


def _cpu(text: str) -> int:
    """A CPU this process may run on."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a CPU number, got {text!r}") from None
    from ..testbed.stallcheck import available_cpus

    allowed = available_cpus()
    if v not in allowed:
        raise argparse.ArgumentTypeError(f"CPU {v} is not available here (allowed: "
                                         f"{', '.join(map(str, allowed))})")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


# ------------------------------------------------------------------- commands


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


json_clean = json_plain  # the CLI's name for it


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
