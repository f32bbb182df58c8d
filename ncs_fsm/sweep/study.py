"""Study files: a sweep described in YAML (``ncs-fsm sweep --study study.yaml``).

The keys are described once, in :data:`STUDY_KEYS` and :data:`TUNE_KEYS`: the loader checks a
file against them and :func:`json_schema` generates the JSON Schema of the format from them
(``tests/test_sweep_study.py`` checks the two agree on good and bad files). A study file is read
by the project's bounded YAML reader (:func:`ncs_fsm.chart.yamlio.read_yaml_file`: at most
``max_file_bytes`` bytes, ``max_yaml_depth`` levels, ``max_yaml_nodes`` values, plain data only);
an axis holds at most ``max_axis_values`` values, a study at most :data:`MAX_STUDY_AXES` axes
(``max_study_axes``) and its grid at most ``max_sweep_points`` points. Every problem found is
one located line (``study.yaml:7: axes.p_drop: ...``), all of them collected in one pass and
raised together as a :class:`~ncs_fsm.errors.LoadError`.

Paths in the file (``diagram``, the charts of ``link``, ``out``) are relative to the study
file's directory; a chart that is not there is looked up as ``--link`` looks it up (the
working directory, then the shipped charts).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from ..chart.spec import Key
from ..chart.yamlio import Node, read_yaml_file
from ..errors import Diagnostic, LoadError, ParameterError, did_you_mean, limit_exceeded
from .grid import Axis, check_count, check_distinct, check_int, grid_points, parse_values

__all__ = ["MAX_STUDY_AXES", "STUDY_KEYS", "TUNE_KEYS", "Study", "json_schema", "load_study"]

MAX_STUDY_AXES = 16  # axes of one study file
ENGINES = ("interpreted", "batch", "compiled")
OPTIMIZERS = ("ga", "de")

STUDY_KEYS: tuple[Key, ...] = (
    Key("study", "str", False, "Name of the study; the title of its figure."),
    Key("description", "str", False, "What the study is for."),
    Key("diagram", "str", False, "Diagram file (default: the shipped paper loop)."),
    Key("axes", "axes", True, "The swept parameters, by name as --set names them; each a "
        "list of values or a text START:STOP:COUNT or V1,V2,... The points are their product, "
        "the last axis varying fastest."),
    Key("set", "scalars", False, "Fixed parameter overrides, by name, as --set NAME=VALUE."),
    Key("link", "links", False, "Links whose chain of charts is replaced, as --link: a list of "
        "chart files, or one text CHART,CHART,..."),
    Key("runs", "count", False, "Realisations per point, the same seeds at every point."),
    Key("seed", "int", False, "Seed of the realisations."),
    Key("horizon", "positive", False, "Simulated time (s)."),
    Key("engine", "str", False, "Chart engine.", ENGINES),
    Key("network", "bool", False, "false: the loop with wires instead of links."),
    Key("gains", "gains", False, "Fixed PI gains {kp, ki}; not with tune."),
    Key("tune", "tune", False, "Tune the gains at every point: true for the tuner's defaults, "
        "or a mapping of its settings.", item="tune"),
    Key("out", "str", False, "Directory of the tables and figure."),
    Key("stem", "name", False, "File names in out: STEM.csv, STEM.jsonl, STEM_heatmap.png or "
        "STEM_lines.png (default sweep)."),
)
TUNE_KEYS: tuple[Key, ...] = (
    Key("bounds", "bounds", False, "Search box [KP_MIN, KP_MAX, KI_MIN, KI_MAX]."),
    Key("optimizer", "str", False, "ga or de.", OPTIMIZERS),
    Key("runs", "count", False, "M: search seeds per candidate."),
    Key("pop", "count", False, "Population size."),
    Key("generations", "count", False, "Generations of the search."),
    Key("seed", "int", False, "Seed of the search seeds and of the optimiser."),
)


@dataclass(frozen=True)
class Study:
    """A study file's content; None where a key is absent (then the command line or the
    defaults decide)."""

    file: str
    name: str
    diagram: str | None
    axes: tuple[Axis, ...]
    sets: tuple[tuple[str, Any], ...] = ()
    links: tuple[tuple[str, tuple[str, ...]], ...] = ()
    runs: int | None = None
    seed: int | None = None
    horizon: float | None = None
    engine: str | None = None
    network: bool | None = None
    gains: tuple[float, float] | None = None
    tune: tuple[tuple[str, Any], ...] | None = None  # the given settings (CLI option names)
    out: str | None = None
    stem: str | None = None
    lines: tuple[tuple[str, int], ...] = ()  # place (axes.p_drop, set.x, link.sc) -> line

    def where(self) -> dict[str, tuple[str, int, str]]:
        """Parameter name -> (file, line, place) of its axis or fixed override."""
        out = {}
        for place, line in self.lines:
            head, _, name = place.partition(".")
            if head in ("axes", "set") and name:
                out[name] = (self.file, line, place)
        return out

    def line(self, place: str) -> int:
        return dict(self.lines).get(place, 0)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _finite(v: Any) -> bool:
    """A number that is a finite float (an integer too large for a float is not)."""
    try:
        return _is_num(v) and math.isfinite(float(v))
    except OverflowError:
        return False


def _kind(v: Any) -> str:
    return {dict: "a mapping", list: "a list", bool: "a boolean", str: "a string",
            type(None): "null"}.get(type(v), "a number")


class _StudyLoader:
    def __init__(self, file: str):
        self.file = file
        self.base = os.path.dirname(os.path.abspath(file))
        self.diags: list[Diagnostic] = []
        self.lines: list[tuple[str, int]] = []

    def err(self, node: Node, place: str, msg: str) -> Any:
        """Record a problem; returns None (the value of what is wrong)."""
        self.diags.append(Diagnostic(self.file, node.line, place, msg))
        return None

    def mapping(self, node: Node, place: str, keys: tuple[Key, ...]) -> dict[str, Node]:
        if not isinstance(node.value, dict):
            self.err(node, place, f"expected a mapping, got {_kind(node.plain())}")
            return {}
        names = tuple(k.name for k in keys)
        out = {}
        for k, v in node.value.items():
            sub = f"{place}.{k}" if place else k
            if k not in names:
                self.err(v, sub, f"unknown key '{k}'" + did_you_mean(k, names))
            else:
                out[k] = v
        for key in keys:
            if key.required and key.name not in node.value:
                self.err(node, f"{place}.{key.name}" if place else key.name,
                         f"missing required key '{key.name}'")
        return out

    def value(self, key: Key, node: Node, place: str) -> Any:
        """The checked value of a simple key, or None (with an error) when it is wrong."""
        v = node.value
        if key.kind in ("str", "name"):
            if not isinstance(v, str) or not v.strip():
                return self.err(node, place, "expected a non-empty string, got " + (
                    "an empty one" if isinstance(v, str) else _kind(v)))
            if key.choices and v not in key.choices:
                close = did_you_mean(v, key.choices)
                return self.err(node, place, f"'{v}' is not one of " + ", ".join(key.choices)
                                + (close if close.startswith("; did") else ""))
            if key.kind == "name" and (os.sep in v or "/" in v or v in (".", "..")):
                return self.err(node, place, f"a file stem, not a path: {v!r}")
            return v
        if key.kind in ("count", "int"):
            low = 1 if key.kind == "count" else None
            if isinstance(v, bool) or not isinstance(v, int) or (low is not None and v < low):
                what = "a whole number >= 1" if low else "a whole number"
                return self.err(node, place, f"expected {what}, got {v!r}")
            return v
        if key.kind == "positive":
            if not _finite(v) or v <= 0:
                return self.err(node, place, f"expected a positive, finite number, got {v!r}")
            return float(v)
        if key.kind == "bool":
            if not isinstance(v, bool):
                return self.err(node, place, f"expected true or false, got {v!r}")
            return v
        raise AssertionError(key.kind)  # pragma: no cover - the table's kinds are all handled

    def axes(self, node: Node) -> tuple[Axis, ...]:
        if not isinstance(node.value, dict) or not node.value:
            self.err(node, "axes", "expected a mapping of one axis or more (NAME: values)")
            return ()
        if len(node.value) > MAX_STUDY_AXES:
            self.err(node, "axes", limit_exceeded("max_study_axes", MAX_STUDY_AXES,
                                                  f"{len(node.value)} axes"))
            return ()
        out = []
        for name, v in node.value.items():
            place = f"axes.{name}"
            self.lines.append((place, v.line))
            try:
                out.append(Axis(name, self.axis_values(v)))
            except ParameterError as exc:
                self.err(v, place, str(exc))
        return tuple(out)

    def axis_values(self, node: Node) -> tuple[Any, ...]:
        v = node.value
        if isinstance(v, str):
            if not v.strip():
                raise ParameterError("expected values, got an empty string")
            return parse_values(v)
        items = v if isinstance(v, list) else [node]
        if not items:
            raise ParameterError("expected one value or more, got an empty list")
        check_count(len(items))
        values = []
        for i, item in enumerate(items):
            x = item.value
            if isinstance(x, dict | list) or x is None:
                raise ParameterError(f"value [{i}]: expected a number or a name, got {_kind(x)}")
            if _is_num(x) and not _finite(x):
                raise ParameterError(f"value [{i}]: expected a finite number, got {x!r}")
            if isinstance(x, int) and not isinstance(x, bool):
                try:
                    check_int(x, str(x))
                except ParameterError as exc:
                    raise ParameterError(f"value [{i}]: {exc}") from None
            values.append(x)
        return check_distinct(tuple(values))

    def entries(self, node: Node, key: str, what: str) -> list[tuple[str, Node, str]]:
        """(name, value, place) of a mapping section, each line remembered; an error when the
        section is not a mapping."""
        if not isinstance(node.value, dict):
            self.err(node, key, f"expected a mapping {what}, got {_kind(node.plain())}")
            return []
        out = []
        for name, v in node.value.items():
            self.lines.append((f"{key}.{name}", v.line))
            out.append((name, v, f"{key}.{name}"))
        return out

    def sets(self, node: Node) -> tuple[tuple[str, Any], ...]:
        out = []
        for name, v, place in self.entries(node, "set", "NAME: VALUE"):
            x = v.value
            if isinstance(x, dict | list) or x is None:
                self.err(v, place, f"expected a number, boolean or name, got {_kind(x)}")
            elif _is_num(x) and not _finite(x):
                self.err(v, place, f"expected a finite number, got {x!r}")
            else:
                out.append((name, x))
        return tuple(out)

    def path(self, text: str) -> str:
        """Relative to the study file when it is there, else as given (a shipped chart)."""
        mine = os.path.join(self.base, text)
        return mine if os.path.exists(mine) else text

    def diagram(self, node: Node, text: str) -> str | None:
        """The diagram's path: relative to the study file, else as the command line finds it
        (here, or a shipped ``charts/NAME``)."""
        from ..resources import resolve_chart_path

        path = self.path(text)
        found = path if os.path.isfile(path) else resolve_chart_path(text)
        if not os.path.isfile(found):
            return self.err(node, "diagram", f"no diagram file '{text}' next to the study file "
                            "or here")
        return found

    def links(self, node: Node) -> tuple[tuple[str, tuple[str, ...]], ...]:
        out = []
        for name, v, place in self.entries(node, "link", "LINK: charts"):
            x = v.plain()
            items = x.split(",") if isinstance(x, str) else x
            if not isinstance(items, list) or not items or not all(
                    isinstance(c, str) and c.strip() for c in items):
                self.err(v, place, "expected a list of chart files or a text CHART,CHART,...")
                continue
            out.append((name, tuple(self.path(c.strip()) for c in items)))
        return tuple(out)

    def gains(self, node: Node) -> tuple[float, float] | None:
        m = self.mapping(node, "gains", (Key("kp", "real", True), Key("ki", "real", True)))
        got = []
        for k in ("kp", "ki"):
            v = m.get(k)
            if v is None:
                continue
            if not _finite(v.value):
                self.err(v, f"gains.{k}", f"expected a finite number, got {v.value!r}")
            else:
                got.append(float(v.value))
        return (got[0], got[1]) if len(got) == 2 else None

    def tune(self, node: Node) -> tuple[tuple[str, Any], ...] | None:
        if node.value is True:
            return ()
        if not isinstance(node.value, dict):
            self.err(node, "tune", f"expected true or a mapping of settings, got "
                     f"{_kind(node.plain())}")
            return None
        out = []
        for k, v in self.mapping(node, "tune", TUNE_KEYS).items():
            place = f"tune.{k}"
            key = next(t for t in TUNE_KEYS if t.name == k)
            x = self.bounds(v, place) if key.kind == "bounds" else self.value(key, v, place)
            if x is not None:
                out.append((k, x))
        return tuple(out)

    def bounds(self, node: Node, place: str) -> tuple[tuple[float, float], ...] | None:
        v = node.plain()
        if not (isinstance(v, list) and len(v) == 4 and all(
                _finite(x) for x in v)):
            return self.err(node, place, "expected [KP_MIN, KP_MAX, KI_MIN, KI_MAX], four "
                            "finite numbers")
        if not (v[0] < v[1] and v[2] < v[3]):
            return self.err(node, place, f"expected min < max for both gains, got {v}")
        return ((float(v[0]), float(v[1])), (float(v[2]), float(v[3])))

    def load(self, root: Node) -> Study:
        if isinstance(root.value, dict) and not {"study", "axes"} & set(root.value):
            for kind, hint in (("chart", ""), ("diagram", "; give it as DIAGRAM")):
                if kind in root.value:  # a file of another kind: one line, not one per key
                    self.err(root.value[kind], "", f"this is a {kind}, not a study (it has a "
                             f"top-level '{kind}:' key and no 'study:' or 'axes:'){hint}")
                    raise LoadError(self.diags)
        top = self.mapping(root, "", STUDY_KEYS)
        simple: dict[str, Any] = {}
        for key in STUDY_KEYS:
            if key.name in top and key.kind in ("str", "name", "count", "int", "positive",
                                                "bool"):
                simple[key.name] = self.value(key, top[key.name], key.name)
        axes = self.axes(top["axes"]) if "axes" in top else ()
        sets = self.sets(top["set"]) if "set" in top else ()
        links = self.links(top["link"]) if "link" in top else ()
        gains = self.gains(top["gains"]) if "gains" in top else None
        tune = self.tune(top["tune"]) if "tune" in top else None
        if "gains" in top and "tune" in top:
            self.err(top["tune"], "tune", "tune searches the gains: give gains or tune, not "
                     "both")
        swept = {a.name for a in axes}
        for name, _ in sets:
            if name in swept:
                self.err(top["set"].value[name], f"set.{name}", f"'{name}' is also an axis; "
                         "give it in one place")
        if gains is not None and swept & {"kp", "ki"}:
            self.err(top["gains"], "gains", "kp or ki is also an axis; give it in one place")
        if axes and not self.diags:
            try:
                grid_points(axes)
            except ParameterError as exc:
                self.err(top["axes"], "axes", str(exc).removeprefix("--grid: "))
        if simple.get("diagram") is not None:
            simple["diagram"] = self.diagram(top["diagram"], simple["diagram"])
        if self.diags:
            raise LoadError(sorted(self.diags, key=lambda d: d.line))
        if simple.get("out") is not None:
            simple["out"] = os.path.join(self.base, simple["out"])
            self.lines.append(("out", top["out"].line))  # where a bad directory is reported
        return Study(self.file, simple.get("study") or os.path.basename(self.file),
                     simple.get("diagram"), axes, sets, links, simple.get("runs"),
                     simple.get("seed"), simple.get("horizon"), simple.get("engine"),
                     simple.get("network"), gains, tune, simple.get("out"), simple.get("stem"),
                     tuple(self.lines))


def load_study(path: str) -> Study:
    """Read and check a study file (LoadError: every problem, one located line each)."""
    return _StudyLoader(path).load(read_yaml_file(path))


_SCALAR = {"type": ["number", "string", "boolean"]}
_KINDS: dict[str, dict[str, Any]] = {
    "str": {"type": "string", "minLength": 1},
    "name": {"type": "string", "minLength": 1, "pattern": "^[^/]+$"},
    "count": {"type": "integer", "minimum": 1},
    "int": {"type": "integer"},
    "positive": {"type": "number", "exclusiveMinimum": 0},
    "bool": {"type": "boolean"},
    "axes": {"type": "object", "minProperties": 1, "maxProperties": MAX_STUDY_AXES,
             "additionalProperties": {"oneOf": [
                 {"type": "string", "minLength": 1},
                 {"type": "array", "minItems": 1, "items": _SCALAR}, {"type": "number"},
                 {"type": "boolean"}]}},
    "scalars": {"type": "object", "additionalProperties": _SCALAR},
    "links": {"type": "object", "additionalProperties": {"oneOf": [
        {"type": "string", "minLength": 1},
        {"type": "array", "minItems": 1, "items": {"type": "string", "minLength": 1}}]}},
    "gains": {"type": "object", "required": ["kp", "ki"], "additionalProperties": False,
              "properties": {"kp": {"type": "number"}, "ki": {"type": "number"}}},
    "bounds": {"type": "array", "minItems": 4, "maxItems": 4, "items": {"type": "number"}},
}


def _object(keys: tuple[Key, ...]) -> dict[str, Any]:
    props = {}
    for k in keys:
        schema: dict[str, Any] = dict(_KINDS[k.kind]) if k.kind != "tune" else {"oneOf": [
            {"const": True}, _object(TUNE_KEYS)]}
        if k.choices:
            schema["enum"] = list(k.choices)
        props[k.name] = {**schema, "description": k.doc}
    return {"type": "object", "additionalProperties": False, "properties": props,
            "required": [k.name for k in keys if k.required]}


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a study file, from :data:`STUDY_KEYS` (a checked file also keeps the
    loader's other rules: distinct values, the limits, min < max, no axis also fixed)."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "ncs_fsm study file (ncs-fsm sweep --study)", **_object(STUDY_KEYS)}
