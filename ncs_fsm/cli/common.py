"""Shared pieces of the command line: the parser class and its help formatter, option types,
JSON output. (Progress: :mod:`.progress`; output paths: :mod:`.outputs`.)"""

from __future__ import annotations

import argparse
import glob
import math
import os
import re
from collections.abc import Sequence
from pathlib import PurePath
from typing import Any, NoReturn

from ..analysis.export import json_plain
from ..errors import printable
from ..resources import CHARTS_DIR, CHARTS_PREFIX, resolve_chart_path

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """A bad option: one line, exit code 2. ``usage`` (argparse's errors only) is printed first."""

    def __init__(self, message: str, usage: str | None = None):
        super().__init__(message)
        self.usage = usage


# A negative number, or a comma-separated list of numbers starting with one (--bounds -1,0.5,0,1),
# is an option's value, not an option (argparse's own pattern knows only -1 and -.5).
_NEGATIVE_NUMBERS = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,[^,]*)*$")


def format_default(value: Any) -> str:
    """A default as a user would type it: ``0,0.5,0,0.3`` for nested tuples, ``on`` for True."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, list | tuple):
        return ",".join(format_default(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def shows_default(action: argparse.Action) -> bool:
    """Whether the help of ``action`` states its default: every default other than none, off,
    empty or suppressed (what "not given" means then is said by the help text itself)."""
    d = action.default
    return not (d is None or d is False or d is argparse.SUPPRESS
                or action.help is argparse.SUPPRESS
                or (isinstance(d, list | tuple | dict | str) and len(d) == 0)
                or isinstance(action, argparse._HelpAction | argparse._VersionAction))


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions and epilogs (the examples) as written; every default shown, as typed."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if not shows_default(action):
            return text
        shown = format_default(action.default).replace("%", "%%")
        if "%(default)s" in text:  # argparse's BooleanOptionalAction adds one itself
            return text.replace("%(default)s", shown)
        return f"{text} (default: {shown})" if text else f"default: {shown}"


def examples(*pairs: tuple[str, str], columns: int = 79) -> str:
    """An epilog of example commands, each with what it does: ``("ncs-fsm x --y", "does z")``.
    The comments go beside the commands, or each on the line above when that would be too wide."""
    width = max(len(cmd) for cmd, _ in pairs)
    beside = all(2 + width + 4 + len(what) <= columns for _, what in pairs)
    lines = ["examples:"]
    for cmd, what in pairs:
        if beside:
            lines.append(f"  {cmd:<{width}}  # {what}" if what else f"  {cmd}")
        else:
            lines += [f"  # {what}"] if what else []
            lines.append(f"  {cmd}")
    return "\n".join(lines)


CHART_PATHS = (f"A relative path charts/NAME that does not exist in the working directory is "
               f"read from the charts shipped with ncs_fsm ({CHARTS_DIR}). So is a pattern "
               f"such as charts/*.yaml that matches nothing there (the shell then passes it "
               f"as it is): it is matched against the shipped charts. A pattern that matches no "
               f"file at all is an error.")


class FileMatches(list[str]):
    """The files a pattern the shell left unexpanded matches (see :func:`chart_file`);
    :func:`expand_file_matches` puts them in place of the pattern after parsing."""

    def __init__(self, pattern: str, files: list[str]):
        super().__init__(files)
        self.pattern = pattern


def chart_file(text: str) -> str:
    """A chart or diagram file given on the command line (see CHART_PATHS).

    A glob pattern that names no file as it is (the shell passes ``charts/*.yaml`` unexpanded
    when nothing matches in the working directory) is matched here: in the working directory,
    then, for a relative ``charts/...`` pattern, against the shipped charts. It gives a
    :class:`FileMatches`, or a one-line UsageError when nothing matches.
    """
    if os.path.exists(text) or not glob.has_magic(text):
        return resolve_chart_path(text)
    found = sorted(glob.glob(text))
    parts = PurePath(text).parts
    if not found and not os.path.isabs(text) and len(parts) >= 2 and parts[0] == CHARTS_PREFIX:
        found = sorted(glob.glob(os.path.join(glob.escape(CHARTS_DIR), *parts[1:])))
    if not found:
        raise UsageError(f"no file matches '{printable(text)}' (here, nor among the shipped "
                         f"charts in {CHARTS_DIR})")
    return FileMatches(text, found)  # type: ignore[return-value]


def expand_file_matches(args: argparse.Namespace) -> None:
    """Put the files of each :class:`FileMatches` in place of its pattern: in a list argument
    (``validate FILE...``) all of them, in a one-file argument the single match."""
    for name, value in args.__dict__.items():
        if isinstance(value, FileMatches):
            if len(value) != 1:
                raise UsageError(f"'{printable(value.pattern)}' matches {len(value)} files; "
                                 f"give one")
            setattr(args, name, value[0])
        elif isinstance(value, list) and any(isinstance(v, FileMatches) for v in value):
            setattr(args, name, [f for v in value
                                 for f in (v if isinstance(v, FileMatches) else [v])])


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBERS

    def short_usage(self) -> str:
        """One line: ``usage: ncs-fsm chart run [options] FILE   (see ... --help)``."""
        fmt = self._get_formatter()
        words = [fmt._format_args(a, a.dest)
                 for a in self._actions if not a.option_strings and a.help is not argparse.SUPPRESS]
        return f"usage: {self.prog} [options] {' '.join(words)}".rstrip() + \
            f"   (see {self.prog} --help)\n"

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        ns, extras = super().parse_known_args(args, namespace)
        if extras:  # reported by the innermost (sub)command, with its own usage line
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}", usage=self.short_usage())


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


def _path(text: str) -> str:
    """A path, read or written: not empty (an empty one would silently mean none)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a path, got an empty one")
    if "\0" in text:  # only from the API: a command line cannot hold one
        raise argparse.ArgumentTypeError(f"a path cannot hold a NUL character, got {text!r}")
    return text


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


# ------------------------------------------------------------------- commands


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


# Times and rates of the test-bed options (time-outs, waits, durations, busy-wait margins, packet
# and step rates) are bounded, so that no value overflows the system's clocks and time-outs
# (select() takes at most a time_t) and none asks for more than a day of waiting.
MAX_OPTION_SECONDS = 86_400  # limit max_option_seconds
MAX_OPTION_RATE_HZ = 1_000_000  # limit max_option_rate_hz: a period of 1 microsecond


def _bounded(v: float, limit: int, name: str, unit: str) -> float:
    if v > limit:
        from ..errors import limit_exceeded

        raise argparse.ArgumentTypeError(limit_exceeded(name, limit, f"got {v:g} {unit}"))
    return v


def _seconds(text: str) -> float:
    """A time-out, a wait or a duration: positive, at most max_option_seconds."""
    return _bounded(_positive(text), MAX_OPTION_SECONDS, "max_option_seconds", "s")


def _seconds0(text: str) -> float:
    """A margin of seconds that may be 0 (``--spin``), at most max_option_seconds."""
    return _bounded(_nonneg(text), MAX_OPTION_SECONDS, "max_option_seconds", "s")


def _rate(text: str) -> float:
    """A rate in Hz: positive, at most max_option_rate_hz."""
    return _bounded(_positive(text), MAX_OPTION_RATE_HZ, "max_option_rate_hz", "Hz")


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
    p.add_argument("diagram", nargs="?", default=None, metavar="DIAGRAM", type=chart_file,
                   help="diagram file (default: the shipped paper loop, charts/paper_loop.yaml; "
                        "a relative charts/NAME not found here is the shipped one)")
    p.add_argument("--kp", type=_number, help="proportional gain, the diagram parameter kp "
                   "(default: the diagram's)")
    p.add_argument("--ki", type=_number, help="integral gain, the diagram parameter ki "
                   "(default: the diagram's)")
    p.add_argument("--p-drop", type=_probability, help="packet drop probability, both links, "
                   "the diagram parameter p_drop (default: the diagram's)")
    p.add_argument("--delay-max", type=_nonneg, help="upper bound of the random delay (s), the "
                   "diagram parameter delay_max (default: the diagram's)")
    p.add_argument("--delay-law", choices=("uniform", "exponential", "constant"),
                   help="law of the random delay, the diagram parameter delay_law (default: the "
                        "diagram's)")
    p.add_argument("--horizon", type=_positive, help="simulated time (s) (default: the "
                   "diagram's horizon)")
    p.add_argument("--seed", type=int, default=0, help="seed of the realisations")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="diagram parameter (kp=0.2) or block parameter (plant.dead_time=0.5, "
                        "sc.packet_drop.p=0.2); repeatable")
    p.add_argument("--out", metavar="DIR", type=_path,
                   help="write logs (CSV, .mat) and figures here")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


# ------------------------------------------------------------------- test-bed
