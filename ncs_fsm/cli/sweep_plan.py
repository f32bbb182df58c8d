"""What ``ncs-fsm sweep`` runs: its options, merged with a study file (``--study``).

Where the file and the command line both give something, **the command line wins**: a scalar
setting (``--runs``, ``--seed``, ``--horizon``, ``--engine``, ``--kp``/``--ki`` over ``gains``,
``--out``, each ``--tune-*`` over the same key of ``tune``) replaces the file's; ``--grid NAME``
replaces the file's axis NAME in its place (a new NAME is added after the file's axes);
``--set NAME`` the file's ``set`` NAME; ``--link LINK`` the file's ``link`` LINK. A parameter swept
on one side and fixed on the other is an error, as it is on the command line alone.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any

from ..errors import Diagnostic, LoadError, ParameterError
from .common import UsageError, parse_sets
from .link_notes import split_link

__all__ = ["SweepPlan", "plan"]


@dataclass(frozen=True)
class SweepPlan:
    """The arguments of :func:`ncs_fsm.sweep.sweep`, and where the outputs go."""

    diagram: Any
    axes: tuple[Any, ...]
    kwargs: dict[str, Any]
    out: str | None
    stem: str = "sweep"
    title: str = ""
    where: dict[str, tuple[str, int, str]] = field(default_factory=dict)
    out_option: str = "--out"  # or the study file's line of ``out`` (the error's location)


def _cli_links(args: argparse.Namespace) -> dict[str, str]:
    links: dict[str, str] = {}
    for item in args.link or ():
        parsed = split_link(item)
        if parsed is None:
            raise UsageError(f"--link {item!r}: expected LINK=CHART[,CHART...]")
        if parsed[0] in links:
            raise UsageError(f"--link {parsed[0]}: given twice")
        links[parsed[0]] = parsed[1]
    return links


def _diagram(path: Any, cli: dict[str, str], study: Any) -> Any:
    """The diagram with its links swapped: the file's ``link`` (errors at its line) and then
    ``--link`` (which wins for a link named in both)."""
    from ..diagram.links import replace_links
    from ..simulate import load

    mine = {n: c for n, c in (study.links if study else ()) if n not in cli}
    if not mine and not cli:
        return path
    spec = load(path)
    for name, chain in mine.items():
        try:
            spec = replace_links(spec, {name: list(chain)}, "link")
        except ParameterError as exc:
            msg = str(exc).removeprefix(f"link {name}")
            place = f"link.{name}" + msg.split(":", 1)[0]
            raise LoadError([Diagnostic(study.file, study.line(f"link.{name}"), place,
                                        msg.split(":", 1)[1].strip())]) from None
    return replace_links(spec, cli, "--link") if cli else spec


def _axes(args: argparse.Namespace, study: Any) -> tuple[tuple[Any, ...], set[str]]:
    from ..sweep import parse_axis

    try:
        cli = [parse_axis(g) for g in args.grid or ()]
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    filed = [a.name for a in study.axes] if study else []
    axes = list(study.axes) if study else []
    replaced: set[str] = set()
    for a in cli:
        if a.name in filed and a.name not in replaced:
            axes[filed.index(a.name)] = a
            replaced.add(a.name)
        else:
            axes.append(a)  # a name given twice on the command line is reported by sweep
    return tuple(axes), {a.name for a in cli}


def _tune(args: argparse.Namespace, study: Any) -> Any:
    from ..sweep.tune_point import TuneSettings
    from .sim import TUNE_DEFAULTS, _bounds

    names = ("bounds", "optimizer", "runs", "pop", "generations", "seed")
    given = {n: getattr(args, f"tune_{n}") for n in names if getattr(args, f"tune_{n}")
             is not None}
    filed = dict(study.tune) if study and study.tune is not None else None
    if not args.tune and filed is None:
        if given:
            raise UsageError(f"--tune-{next(iter(given))}: give --tune too (or tune: in the "
                             "study file)")
        return None
    got = {**TUNE_DEFAULTS, "seed": None, **(filed or {}), **given}  # None: seed + 1
    bounds = got["bounds"] if isinstance(got["bounds"], tuple) else _bounds(got["bounds"])
    return TuneSettings(bounds, got["optimizer"], got["pop"], got["generations"], got["runs"],
                        got["seed"])


def _as_set_text(v: Any) -> str:
    """A file's fixed value as ``--set`` gives it (text), so that a study and the equivalent
    command are the same content (the same output and cache keys)."""
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def plan(args: argparse.Namespace) -> SweepPlan:
    """The sweep of ``args`` (with ``args.study`` loaded, when given)."""
    from ..sweep.study import load_study

    study = load_study(args.study) if args.study else None
    axes, cli_axes = _axes(args, study)
    if not axes:
        raise UsageError("sweep: give at least one --grid NAME=START:STOP:COUNT (or --study)")
    cli_sets = parse_sets(args.set)
    sets: dict[str, Any] = {k: _as_set_text(v) for k, v in (study.sets if study else ())
                            if k not in cli_sets}
    sets.update(cli_sets)
    cli_links = _cli_links(args)
    diagram = _diagram(args.diagram or (study.diagram if study else None), cli_links, study)
    gains = study.gains if study and study.gains else (None, None)

    def pick(cli: Any, key: str, default: Any = None) -> Any:
        if cli is not None:
            return cli
        v = getattr(study, key) if study else None
        return default if v is None else v

    seed = pick(args.seed, "seed", 0)
    network = False if args.no_network else pick(None, "network", True)
    kwargs = {"kp": gains[0] if args.kp is None else args.kp,
              "ki": gains[1] if args.ki is None else args.ki,
              "p_drop": args.p_drop, "delay_max": args.delay_max, "delay_law": args.delay_law,
              "horizon": pick(args.horizon, "horizon"), "seed": seed, "sets": sets,
              "runs": pick(args.runs, "runs", 16), "engine": pick(args.engine, "engine"),
              "network": network, "tune": _tune(args, study)}
    where = {} if study is None else {
        n: w for n, w in study.where().items()
        if n not in cli_axes and n not in cli_sets}
    out_option = "--out" if args.out is not None or study is None else \
        f"{study.file}:{study.line('out')}: out"
    return SweepPlan(diagram, axes, kwargs, pick(args.out, "out"),
                     (study.stem if study else None) or "sweep",
                     study.name if study else "", where, out_option)
