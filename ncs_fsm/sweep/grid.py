"""The grid of a sweep: axes ``NAME=START:STOP:COUNT`` or ``NAME=V1,V2,...``, their product.

``NAME`` is what ``simulate --set`` accepts: a diagram parameter (``p_drop``) or a block or chart
parameter (``plant.dead_time``, ``sc.packet_drop.p``). The points are the product of the axes in
the order given, the last axis varying fastest ("grid order"). Limits: :data:`MAX_POINTS` points
(``max_sweep_points``), :data:`MAX_AXIS_VALUES` values per axis (``max_axis_values``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError, limit_exceeded

MAX_POINTS = 10_000
MAX_AXIS_VALUES = 1_000

__all__ = ["MAX_AXIS_VALUES", "MAX_POINTS", "Axis", "check_count", "check_distinct", "check_int",
           "grid_points", "parse_axis", "parse_values"]


@dataclass(frozen=True)
class Axis:
    """One parameter of a sweep and its values, in order."""

    name: str
    values: tuple[Any, ...]


def _value(text: str) -> Any:
    """A number where the text is one (``0.1``, ``3``), else the text (``uniform``)."""
    t = text.strip()
    try:
        n = int(t)
    except ValueError:
        pass
    else:
        return check_int(n, t)
    try:
        v = float(t)
    except ValueError:
        return t
    if not math.isfinite(v):
        raise ParameterError(f"expected a finite number, got {t!r}")
    return v


def check_int(n: int, text: str) -> int:
    """A whole number of a grid: at most 2**63 in size (as --grid and a study file read it)."""
    if abs(n) > 2 ** 63:
        raise ParameterError(f"expected a finite number of at most 2**63, got {text[:20]}...")
    return n


def _tidy(v: float) -> float:
    """linspace's 0.15000000000000002 as 0.15 (12 significant digits)."""
    return float(f"{v:.12g}")


def parse_values(rest: str) -> tuple[Any, ...]:
    """``0:0.4:9`` (COUNT evenly spaced values, both ends included) or ``0,0.1,0.2`` (the values
    as listed). Bad text: ParameterError saying what is wrong (not where)."""
    if ":" in rest:
        parts = rest.split(":")
        if len(parts) != 3:
            raise ParameterError("expected START:STOP:COUNT")
        start, stop, count = (_value(p) for p in parts)
        if not isinstance(start, int | float) or not isinstance(stop, int | float):
            raise ParameterError("START and STOP must be numbers")
        if not isinstance(count, int) or count < 1:
            raise ParameterError(f"COUNT must be a whole number >= 1, got {parts[2]!r}")
        check_count(count)
        step = (stop - start) / (count - 1) if count > 1 else 0.0
        return check_distinct(tuple(_tidy(start + i * step) for i in range(count)))
    items = rest.split(",")
    if any(not x.strip() for x in items):
        raise ParameterError("empty value in the list")
    check_count(len(items))
    return check_distinct(tuple(_value(x) for x in items))


def check_count(count: int) -> None:
    if count > MAX_AXIS_VALUES:
        raise ParameterError(limit_exceeded("max_axis_values", MAX_AXIS_VALUES,
                                            f"{count} values"))


def check_distinct(values: tuple[Any, ...]) -> tuple[Any, ...]:
    """``values``, none of them twice; numbers are compared as the sweep's cache keys them (1
    and 1.0 are the same parameter value)."""
    seen: dict[str, Any] = {}
    for v in values:
        key = repr(float(v)) if isinstance(v, int | float) and not isinstance(v, bool) else repr(v)
        if key in seen:
            same = "" if repr(seen[key]) == repr(v) else f" ({seen[key]!r} and {v!r} are one value)"
            raise ParameterError("a value is listed twice" + same)
        seen[key] = v
    return values


def parse_axis(text: str, option: str = "--grid") -> Axis:
    """``p_drop=0:0.4:9`` or ``delay_max=0,0.1,0.2`` (see :func:`parse_values`). Bad text:
    ParameterError naming it."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    where = f"{option} {text!r}"
    if not sep or not name or not rest.strip():
        raise ParameterError(f"{where}: expected NAME=START:STOP:COUNT or NAME=V1,V2,...")
    try:
        return Axis(name, parse_values(rest))
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def grid_points(axes: tuple[Axis, ...]) -> list[dict[str, Any]]:
    """The points of the grid in grid order (the last axis varying fastest)."""
    names = [a.name for a in axes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ParameterError(f"--grid {sorted(dup)[0]}: given twice")
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_POINTS:
        raise ParameterError("--grid: " + limit_exceeded("max_sweep_points", MAX_POINTS,
                                                         f"{total} points"))
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(a.values for a in axes))]
