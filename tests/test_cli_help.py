"""The command line explains itself: every (sub)command's --help has examples (which parse) and
shows every default; every option has help text; --version; a usage error shows the command's
usage line, then one error line, exit 2; negative numbers work as option values."""

from __future__ import annotations

import argparse
import importlib.metadata
import shlex

import pytest

import ncs_fsm
from ncs_fsm.cli import build_parser, main
from ncs_fsm.cli.common import format_default, shows_default

Capture = pytest.CaptureFixture[str]


def _parsers() -> list[argparse.ArgumentParser]:
    """Every parser of the tree: ncs-fsm, its commands and their commands."""
    out, todo = [], [build_parser()]
    while todo:
        p = todo.pop(0)
        out.append(p)
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                todo.extend(a.choices.values())
    return out


PARSERS = _parsers()
IDS = [p.prog for p in PARSERS]


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_the_tree_is_walked() -> None:
    progs = set(IDS)
    for cmd in ("validate", "chart run", "chart show", "chart schema", "simulate", "tune",
                "testbed plant", "testbed controller", "testbed run", "testbed linktest",
                "testbed stallcheck"):
        assert f"ncs-fsm {cmd}" in progs


@pytest.mark.parametrize("parser", PARSERS, ids=IDS)
def test_every_option_has_help(parser: argparse.ArgumentParser) -> None:
    missing = [a.option_strings or a.dest for a in parser._actions
               if not isinstance(a, argparse._HelpAction) and a.help is not argparse.SUPPRESS
               and not isinstance(a, argparse._SubParsersAction) and not (a.help or "").strip()]
    assert not missing, f"{parser.prog}: options without help: {missing}"
    for a in parser._actions:  # the commands listed under a group command
        if isinstance(a, argparse._SubParsersAction):
            assert all((c.help or "").strip() for c in a._choices_actions), parser.prog


@pytest.mark.parametrize("parser", PARSERS, ids=IDS)
def test_every_command_has_examples_that_parse(parser: argparse.ArgumentParser) -> None:
    epilog = parser.epilog or ""
    assert epilog.startswith("examples:\n"), f"{parser.prog} has no examples"
    lines = [ln.strip() for ln in epilog.splitlines()[1:]
             if ln.strip() and not ln.strip().startswith("#")]  # a comment on a line of its own
    assert lines
    assert parser.format_help().rstrip().endswith(epilog.rstrip())  # shown as written
    for line in lines:
        assert (line + " ").startswith(parser.prog + " "), line
        words = shlex.split(line.split(" # ")[0])
        for stop in (">", "|"):  # shell plumbing is not an argument
            if stop in words:
                words = words[:words.index(stop)]
        build_parser().parse_args(words[1:])  # raises UsageError if an example is wrong


@pytest.mark.parametrize("parser", PARSERS, ids=IDS)
def test_every_default_is_shown(parser: argparse.ArgumentParser) -> None:
    text = _flat(parser.format_help())
    for a in parser._actions:
        if not shows_default(a):
            continue
        shown = format_default(a.default)
        own = _flat((a.help or "").replace("%(default)s", shown))
        assert own in text, (parser.prog, a.option_strings, own)
        start = text.index(own)
        assert f"(default: {shown})" in text[start:start + len(own) + len(shown) + 12], \
            (parser.prog, a.option_strings, text[start:start + len(own) + 40])


@pytest.mark.parametrize(("argv", "option", "shown"), [
    (["tune"], "--bounds", "(default: 0,0.5,0,0.3)"),
    (["simulate"], "--chunk", "(default: 1000)"),
    (["testbed", "run"], "--pin", "(default: on)"),
    (["testbed", "linktest"], "--duration", "(default: 5)"),
])
def test_defaults_are_written_as_typed(argv: list[str], option: str, shown: str,
                                       capsys: Capture) -> None:
    assert main([*argv, "--help"]) == 0
    text = _flat(capsys.readouterr().out)
    listing = text[text.index(" options: "):]  # past the usage
    after = listing[listing.index(f" {option}"):]
    assert shown in after[:200], after[:200]


def test_version(capsys: Capture) -> None:
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out == f"ncs-fsm {ncs_fsm.__version__}\n"
    assert ncs_fsm.__version__ == importlib.metadata.version("ncs_fsm")


@pytest.mark.parametrize(("argv", "usage", "error"), [
    (["simulate", "--runs", "0"], "usage: ncs-fsm simulate [options] [DIAGRAM]",
     "error: ncs-fsm simulate: argument --runs: must be at least 1, got 0"),
    (["simulate", "--nope"], "usage: ncs-fsm simulate [options] [DIAGRAM]",
     "error: ncs-fsm simulate: unrecognized arguments: --nope"),
    (["chart", "run"], "usage: ncs-fsm chart run [options] FILE",
     "error: ncs-fsm chart run: the following arguments are required: FILE"),
    (["chart"], "usage: ncs-fsm chart [options] COMMAND ...",
     "error: ncs-fsm chart: the following arguments are required: COMMAND"),
    ([], "usage: ncs-fsm [options] COMMAND ...",
     "error: ncs-fsm: the following arguments are required: COMMAND"),
    (["tune", "--bounds", "-1,0.5,0"], "usage: ncs-fsm tune [options] [DIAGRAM]",
     "error: ncs-fsm tune: argument --bounds: expected KP_MIN,KP_MAX,KI_MIN,KI_MAX with min < "
     "max, got '-1,0.5,0'"),
])
def test_usage_error_shows_the_usage_line(argv: list[str], usage: str, error: str,
                                          capsys: Capture) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert captured.out == "" and len(lines) == 2, lines
    assert lines[0].startswith(usage + "   (see ") and lines[0].endswith(" --help)"), lines[0]
    assert lines[1] == error


def test_errors_after_parsing_stay_one_line(capsys: Capture) -> None:
    """A bad value found by the command itself (not argparse) is one line, no usage."""
    assert main(["chart", "run", "charts/packet_drop.yaml", "--set", "q=1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: --set: ")


@pytest.mark.parametrize(("argv", "dest", "value"), [
    (["tune", "--bounds", "-1,0.5,0,0.3"], "bounds", ((-1.0, 0.5), (0.0, 0.3))),
    (["tune", "--bounds=-1,0.5,-0.2,0.3"], "bounds", ((-1.0, 0.5), (-0.2, 0.3))),
    (["tune", "--bounds", "-.5,1e-1,0,0.3"], "bounds", ((-0.5, 0.1), (0.0, 0.3))),
    (["tune"], "bounds", ((0.0, 0.5), (0.0, 0.3))),
    (["simulate", "--kp", "-1e-3"], "kp", -0.001),
    (["simulate", "--kp", "-5"], "kp", -5.0),
    (["testbed", "plant", "--safe-u", "-0.25"], "safe_u", -0.25),
])
def test_negative_values(argv: list[str], dest: str, value: object) -> None:
    assert getattr(build_parser().parse_args(argv), dest) == value


def test_an_option_after_a_negative_value_is_still_an_option() -> None:
    args = build_parser().parse_args(["tune", "--bounds", "-1,0.5,0,0.3", "--pop", "4"])
    assert args.pop == 4 and args.bounds == ((-1.0, 0.5), (0.0, 0.3))


@pytest.mark.parametrize(("argv", "shown"), [
    (["validate", "x.yaml", "--zz\x1b[2J\nline2"], "--zz\\x1b[2J\\nline2"),
    (["simulate", "--kp", "\x1b[31m1"], "'\\x1b[31m1'"),
    (["simulate", "--kp", "x" * 100_000], " ... "),
    (["frobnicate" + "x" * 100_000], " ... "),
])
def test_a_value_echoed_in_an_error_is_escaped_and_shortened(argv: list[str], shown: str,
                                                             capsys: Capture) -> None:
    """The audit: argparse echoes what it was given; an escape sequence or a line break in it
    reached the terminal, and a 100 000-character value made a 100 000-character line."""
    assert main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and shown in lines[1], lines
    assert all(line.isprintable() and len(line) < 1100 for line in lines)
