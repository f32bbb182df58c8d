"""The values of a diagram once its ``$names`` are replaced: block parameters, times, the horizon.

Also the base step (the gcd of the sample times) and the number of base steps of a run.

A value can come from the diagram file, from a diagram parameter (``$kp``) or from an override
(``--set plant.dead_time=0.5``, ``build(spec, {"kp": 0.2})``, a string when it comes from the
command line). :func:`number_problem` says what is wrong with one, whatever its source; the
builder adds where it came from.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import threading
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from fractions import Fraction
from typing import Any

from ..chart import yamlio
from ..chart.loader import load_chart_node
from ..chart.model import ChartModel
from ..errors import Diagnostic, LoadError, ParameterError, limit_exceeded
from .file import PARAM_KINDS, DiagramSpec, finite, shown

TOL = 1e-9

MAX_HORIZON_STEPS = 1_000_000  # base steps of one run (horizon / base step); dead time too
MIN_HORIZON_STEPS = 2  # base steps of one run at least: the step metrics need two samples

_WANT = {"real": "a finite number", "time": "a finite number of seconds >= 0",
         "period": "a finite number of seconds > 0", "weight": "a finite number >= 0"}


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    return {bool: "a boolean", dict: "a mapping", list: "a list"}.get(type(v), type(v).__name__)


def number_problem(kind: str, v: Any) -> str | None:
    """Why ``v`` is not a value of ``kind`` (real, time, period, weight), or None."""
    want = _WANT[kind]
    if isinstance(v, bool) or v is None or isinstance(v, dict | list):
        return f"expected {want}, got {_kind(v)}"
    try:
        x = float(v)
    except OverflowError:
        return f"expected {want}, got {shown(v)}"
    except (TypeError, ValueError):
        return f"expected {want}, got {shown(v)}"
    if not math.isfinite(x):
        return f"expected {want}, got {shown(v)}"
    if (kind == "period" and x <= 0) or (kind in ("time", "weight") and x < 0):
        return f"expected {want}, got {shown(v)}"
    return None


def reals_problem(v: Any) -> str | None:
    """Why ``v`` is not a non-empty list of finite numbers (a transfer function's coefficients)."""
    if not isinstance(v, list | tuple) or not v:
        return f"expected a non-empty list of finite numbers, got {shown(v)}"
    for x in v:
        problem = number_problem("real", x)
        if problem:
            return problem.replace("expected a finite number", "expected finite numbers", 1)
    return None


def flag(v: Any, name: str) -> bool:
    """A boolean block parameter, also from a ``--set name=false`` string."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip().lower() in ("true", "false"):
        return v.strip().lower() == "true"
    raise ValueError(f"'{name}' must be true or false, not {shown(v)}")


def like(old: Any, new: Any, name: str) -> Any:
    """Convert an override of a diagram parameter to the type of the parameter's value."""
    if isinstance(new, str) and not isinstance(old, str):
        try:
            if isinstance(old, bool):
                if new.lower() not in ("true", "false"):
                    raise ValueError
                return new.lower() == "true"
            return int(new) if isinstance(old, int) and new.strip().lstrip("-").isdigit() \
                else float(new)
        except ValueError:
            kind = type(old).__name__
            raise ParameterError(f"parameter '{name}' expects {'an' if kind == 'int' else 'a'} "
                                 f"{kind}, got {shown(new)}") from None
    return new


def param_kind(block_type: str, key: str) -> str:
    return PARAM_KINDS[block_type][key]


SHARED_MODELS = 64  # chart models kept per process, by path and content
_SHARED: OrderedDict[tuple[str, str], ChartModel] = OrderedDict()
_SHARED_LOCK = threading.Lock()


class _Sources:
    def __init__(self, given: Mapping[str, str]):
        self.given = given
        self.seen: dict[str, str] = {}


_SOURCES = threading.local()


@contextlib.contextmanager
def chart_sources(given: Mapping[str, str] | None = None) -> Iterator[dict[str, str]]:
    """Within it (in this thread), :func:`shared_chart` takes a chart's text from ``given``
    (path -> text) instead of reading the file when the path is there, and notes every text
    it took in the dict it yields. The caller of a parallel run builds the diagram once in
    here and ships the texts with the jobs; a worker builds from them, never from the disk.
    Nested, it takes the texts given to the enclosing one too."""
    before: _Sources | None = getattr(_SOURCES, "now", None)
    _SOURCES.now = src = _Sources({**(before.given if before is not None else {}),
                                   **(given or {})})
    try:
        yield src.seen
    finally:
        _SOURCES.now = before


def shared_chart(path: str) -> ChartModel:
    """:func:`~ncs_fsm.chart.loader.load_chart`, the model shared by every build of this
    process while the file's text is the same (models are frozen): a sweep or a worker builds
    many diagrams of the same charts, and parsing them again was most of a build."""
    src: _Sources | None = getattr(_SOURCES, "now", None)
    text = src.given.get(path) if src is not None else None
    if text is None:
        text = yamlio.read_text_file(path)
    if src is not None:
        src.seen[path] = text
    key = (path, hashlib.sha256(text.encode("utf-8")).hexdigest())
    with _SHARED_LOCK:  # threads of one process (a Dask worker's) share the models
        got = _SHARED.get(key)
        if got is not None:
            _SHARED.move_to_end(key)
            return got
    got = load_chart_node(yamlio.read_yaml(text, path), path)  # not under the lock: slow
    with _SHARED_LOCK:
        _SHARED[key] = got
        while len(_SHARED) > SHARED_MODELS:
            _SHARED.popitem(last=False)
    return got


class ChartCache:
    """Each chart file of one build loaded once (the sample times and the blocks both need it)."""

    def __init__(self) -> None:
        self.models: dict[str, ChartModel | LoadError] = {}

    def load(self, path: str) -> ChartModel:
        if path not in self.models:
            try:
                self.models[path] = shared_chart(path)
            except LoadError as exc:
                self.models[path] = exc
        got = self.models[path]
        if isinstance(got, LoadError):
            raise got
        return got


def base_step_of(spec: DiagramSpec, times: list[float]) -> float:
    if spec.base_step is not None:
        return spec.base_step
    fr = [Fraction(t).limit_denominator(10**9) for t in times if t and t > 0]
    if not fr:
        return 0.01
    g = fr[0]
    for f in fr[1:]:
        g = Fraction(math.gcd(g.numerator * f.denominator, f.numerator * g.denominator),
                     g.denominator * f.denominator)
    return float(g)


def sample_times(spec: DiagramSpec, params: dict[str, Any],
                  cache: ChartCache | None = None) -> list[float]:
    cache = cache or ChartCache()
    out: list[float] = []
    for b in spec.blocks:
        p = dict(b.params)
        vals: list[Any] = []
        if b.type == "packetize" or (b.type == "pi" and p.get("form") == "discrete"):
            vals = [p.get("period")]
        elif b.type in ("link", "chart"):
            stages = [(s.chart, s.sample_time) for s in b.stages] if b.type == "link" else \
                [(p.get("file"), p.get("sample_time") or None)]
            for path, st in stages:
                if st is not None:
                    vals.append(st)
                elif isinstance(path, str):
                    with contextlib.suppress(LoadError):  # reported when the block is built
                        vals.append(cache.load(path).sample_time)
        for v in vals:
            if isinstance(v, str) and v.startswith("$"):
                v = params.get(v[1:])
            if isinstance(v, int | float) and not isinstance(v, bool) and finite(v) and v > 0:
                out.append(float(v))  # a bad one is reported when its block is built
    return out


def seconds(name: str, v: Any, file: str, line: int) -> float:
    """The base step or the horizon: positive and finite, from the file (line > 0) or an
    argument (an override of the API or command line)."""
    problem = number_problem("period", v)
    if problem is None:
        return float(v)
    msg = f"{name} must be a positive number of seconds: {problem}"
    if line > 0:
        raise LoadError([Diagnostic(file, line, name, msg)])
    raise ParameterError(msg)


def horizon_ticks(spec: DiagramSpec, h: float, horizon: float, from_file: bool) -> int:
    """Base steps of the horizon, at most max_horizon_steps."""
    x = horizon / h
    if not x <= MAX_HORIZON_STEPS:
        msg = limit_exceeded("max_horizon_steps", MAX_HORIZON_STEPS,
                             f"a horizon of {horizon:g} s is {x:.3g} base steps of {h:g} s")
        if from_file:
            raise LoadError([Diagnostic(spec.file, spec.horizon_line, "horizon", msg)])
        raise ParameterError(f"horizon: {msg}")
    ticks = int(round(x))
    if abs(ticks * h - horizon) > TOL * horizon:
        ticks = math.ceil(x)
    if ticks < MIN_HORIZON_STEPS:  # a step response needs two samples
        msg = (f"a horizon of {horizon:g} s is {ticks} base step{'s' if ticks != 1 else ''} of "
               f"{h:g} s; give at least {MIN_HORIZON_STEPS} ({MIN_HORIZON_STEPS * h:g} s)")
        if from_file:
            raise LoadError([Diagnostic(spec.file, spec.horizon_line, "horizon", msg)])
        raise ParameterError(f"horizon: {msg}")
    return ticks
