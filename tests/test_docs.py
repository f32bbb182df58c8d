"""The documentation's examples are real: every chart and diagram in docs/*.md loads (or fails
with the message the text says), every traced run prints what the text shows, every Python block
runs, and the README's plain ``ncs-fsm validate/chart`` commands succeed.

Conventions in the Markdown (an HTML comment right before a fenced block, blank lines allowed):

- a ```yaml block with a top-level ``chart:`` key is a whole chart and must load without errors
  or warnings;
- ``<!-- error: FRAGMENT -->`` before it: loading must fail and the error text contain FRAGMENT
  (the example is loaded as file ``example.yaml``, so messages can be quoted in full);
- ``<!-- warning: FRAGMENT -->``: it loads, with a warning containing FRAGMENT;
- a ```text block right after an error example is the complete error output, line by line;
- ``<!-- trace: ARGS -->``: the next ```text block is exactly what
  ``ncs-fsm chart run example.yaml --trace ARGS`` prints on stderr, and a ```csv block right after
  it exactly the outputs it writes; every traced chart is also replayed on the batch engine (3
  lanes, seeds 0-2) and the IR-scalar path, which must give the reference engine's labels, fired
  transitions, configurations and outputs (or the same error);
- a ```yaml block with a top-level ``diagram:`` key is a whole diagram; it is built next to copies
  of the shipped charts (``<!-- error: FRAGMENT -->`` works for diagrams too);
- every ```python block is run from the repository root.
"""

from __future__ import annotations

import glob
import json
import re
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from conftest import CHARTS_DIR, ROOT

from ncs_fsm.chart.lang import builtins as bi
from ncs_fsm.chart.loader import load_chart_text
from ncs_fsm.chart.spec import SECTIONS, json_schema
from ncs_fsm.chart.yamlio import read_yaml
from ncs_fsm.cli import main
from ncs_fsm.diagram.build import build
from ncs_fsm.diagram.file import BLOCK_TYPES, STAGE_KEYS, TOP_KEYS, load_diagram_spec
from ncs_fsm.errors import LoadError, NcsError

DOCS = ROOT / "docs"
DOC_FILES = ("chart-format.md", "diagram-format.md", "engine-semantics.md", "api.md",
             "network-models.md")
_FENCE = re.compile(r"^```(\w*)\s*$")
_MARK = re.compile(r"^<!--\s*(error|warning|trace):\s*(.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Snippet:
    doc: str
    line: int  # line of the opening fence
    lang: str
    text: str
    mark: str | None  # error | warning | trace
    arg: str
    follow: str | None  # the next block if it is ```text (a trace, or an error's full output)
    csv: str | None  # for traces: the ```csv block after the text block (the outputs)

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"

    def top_key(self, key: str) -> bool:
        return re.search(rf"^{key}\s*:", self.text, re.MULTILINE) is not None


def snippets(path: Path) -> list[Snippet]:
    """The fenced blocks of a Markdown file, with the directive comment standing before each."""
    lines = path.read_text(encoding="utf-8").splitlines()
    raw: list[tuple[int, str, str, str | None, str]] = []
    mark: tuple[str, str] | None = None
    i = 0
    while i < len(lines):
        line = lines[i]
        m = _MARK.match(line.strip())
        if m:
            mark = (m[1], m[2])
        elif _FENCE.match(line):
            lang = _FENCE.match(line)[1]  # type: ignore[index]
            j = i + 1
            while j < len(lines) and lines[j].strip() != "```":
                j += 1
            body = "\n".join(lines[i + 1:j]) + "\n"
            raw.append((i + 1, lang, body, *(mark or (None, ""))))
            mark = None
            i = j
        elif line.strip():
            mark = None  # a directive applies only to the block right after it
        i += 1
    out = []
    for n, (line_no, lang, body, kind, arg) in enumerate(raw):
        later = raw[n + 1:n + 3]
        follow = csv = None
        if kind in ("trace", "error") and later and later[0][1] == "text":
            follow = later[0][2]
            if kind == "trace" and len(later) > 1 and later[1][1] == "csv":
                csv = later[1][2]
        out.append(Snippet(path.name, line_no, lang, body, kind, arg, follow, csv))
    return out


def _all() -> list[Snippet]:
    return [s for name in DOC_FILES if (DOCS / name).exists() for s in snippets(DOCS / name)]


SNIPPETS = _all()
CHARTS = [s for s in SNIPPETS if s.lang == "yaml" and s.top_key("chart")]
DIAGRAMS = [s for s in SNIPPETS if s.lang == "yaml" and s.top_key("diagram")]
PYTHON = [s for s in SNIPPETS if s.lang == "python"]
TRACES = [s for s in CHARTS if s.mark == "trace"]


def _ids(items: list[Snippet]) -> list[str]:
    return [s.id for s in items]


def test_the_docs_exist_and_have_examples() -> None:
    for name in DOC_FILES:
        assert (DOCS / name).is_file(), name
    per_doc = {name: [s for s in CHARTS if s.doc == name] for name in DOC_FILES}
    assert len(per_doc["chart-format.md"]) >= 10
    assert sum(1 for s in per_doc["chart-format.md"] if s.mark == "error") >= 10
    assert len(per_doc["engine-semantics.md"]) >= 3
    assert TRACES and DIAGRAMS and PYTHON


@pytest.mark.parametrize("snip", CHARTS, ids=_ids(CHARTS))
def test_chart_example(snip: Snippet) -> None:
    if snip.mark == "error":
        with pytest.raises(LoadError) as info:
            load_chart_text(snip.text, "example.yaml")
        assert snip.arg in str(info.value), str(info.value)
        if snip.follow is not None:  # the complete list of errors, one per line
            assert str(info.value).splitlines() == snip.follow.splitlines()
        return
    model = load_chart_text(snip.text, "example.yaml")
    warnings = "\n".join(model.warnings)
    if snip.mark == "warning":
        assert snip.arg in warnings, warnings
    else:
        assert not model.warnings, warnings
    # a chart the loader accepts is also accepted by the shipped JSON Schema
    jsonschema.validate(read_yaml(snip.text, "example.yaml").plain(), json_schema())


@pytest.mark.parametrize("snip", TRACES, ids=_ids(TRACES))
def test_trace_example(snip: Snippet, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert snip.follow is not None, "a trace example needs a ```text block after the chart"
    path = tmp_path / "example.yaml"
    path.write_text(snip.text, encoding="utf-8")
    code = main(["chart", "run", str(path), "--trace", "--out", str(tmp_path / "out.csv"),
                 *shlex.split(snip.arg)])
    err = capsys.readouterr().err
    assert err.splitlines() == snip.follow.splitlines()
    failed = any(line.startswith("error:") for line in snip.follow.splitlines())
    assert code == (1 if failed else 0)
    if snip.csv is not None:
        rows = (tmp_path / "out.csv").read_text(encoding="utf-8").splitlines()
        assert rows == snip.csv.splitlines()


_SEEDS = (0, 1, 2)  # the batch engine's lanes; each is compared with the reference at its seed


def _replay(snip: Snippet) -> int:
    args = shlex.split(snip.arg)
    assert args[0] == "--ticks" and len(args) == 2, "only --ticks is replayed here"
    return int(args[1])


def _plain(value: Any, lane: int | None = None) -> object:
    """An output as lists (one lane of a batch output); a packet frame field by field."""
    if isinstance(value, tuple):
        return tuple(_plain(f, lane) for f in value)
    return np.asarray(value if lane is None else value[lane]).tolist()


def _outputs(outputs: dict[str, Any], lane: int | None = None) -> dict[str, object]:
    return {k: _plain(v, lane) for k, v in outputs.items()}


def _record(rec: Any) -> tuple[object, ...]:
    """A tick of the reference or IR-scalar path: action labels, fired labels, configuration
    after, outputs."""
    return (tuple(rec.actions), tuple(rec.fired_all), rec.state_after, _outputs(rec.outputs))


def _lane(batch: Any, lane: int) -> tuple[object, ...]:
    return (tuple(batch.last_actions()[lane]), tuple(batch.last_fired()[lane]),
            batch.state_names()[lane], _outputs(batch.outputs(), lane))


@pytest.mark.parametrize("snip", TRACES, ids=_ids(TRACES))
def test_traced_examples_are_the_same_in_every_engine(snip: Snippet) -> None:
    """Every traced chart example runs its ticks on the reference engine (one instance per seed
    of ``_SEEDS``), on the batch engine (one lane per seed) and on the IR-scalar path (seed 0):
    the same action labels, fired labels, configuration and outputs at every tick, or the same
    error at the same tick (the batch engine names the first failing lane)."""
    from ncs_fsm.engine.batch import BatchChart
    from ncs_fsm.engine.instance import ChartInstance
    from ncs_fsm.engine.ir_scalar import IRScalarChart

    model = load_chart_text(snip.text, "example.yaml")
    refs = [ChartInstance(model, seed=k) for k in _SEEDS]
    batch = BatchChart(model, len(_SEEDS), seeds=list(_SEEDS), trace=True)
    scalar = IRScalarChart(model, seed=_SEEDS[0])
    for tick in range(_replay(snip)):
        records: list[tuple[object, ...]] = []
        errors: dict[int, str] = {}
        for lane, ref in enumerate(refs):
            try:
                records.append(_record(ref.step_record({})))
            except NcsError as exc:
                errors[lane] = str(exc)
        if errors:
            first = min(errors)
            with pytest.raises(NcsError) as info:
                batch.step({})
            assert str(info.value).replace(f" in lane {first}", "", 1) == errors[first], tick
            if 0 in errors:
                with pytest.raises(NcsError) as info:
                    scalar.step({})
                assert str(info.value) == errors[0], tick
            return
        batch.step({})
        assert [_lane(batch, lane) for lane in range(len(refs))] == records, tick
        assert _record(scalar.step_record({})) == records[0], tick


@pytest.mark.parametrize("snip", DIAGRAMS, ids=_ids(DIAGRAMS))
def test_diagram_example(snip: Snippet, tmp_path: Path) -> None:
    for chart in CHARTS_DIR.glob("*.yaml"):
        shutil.copy(chart, tmp_path / chart.name)
    shutil.copytree(CHARTS_DIR / "links", tmp_path / "links")  # the link models (issue 15)
    shutil.copytree(CHARTS_DIR / "examples", tmp_path / "examples")
    path = tmp_path / "example.yaml"
    path.write_text(snip.text, encoding="utf-8")
    if snip.mark == "error":
        with pytest.raises(NcsError) as info:
            build(load_diagram_spec(str(path)))
        assert snip.arg in str(info.value), str(info.value)
        return
    d = build(load_diagram_spec(str(path)))
    assert d.blocks


@pytest.mark.parametrize("snip", PYTHON, ids=_ids(PYTHON))
def test_python_example(snip: Snippet, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    code = compile(snip.text, snip.id, "exec")
    exec(code, {"__name__": "doc_example"})  # noqa: S102 - our own documentation's examples


def _readme_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    cmds = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.DOTALL):
        for line in block.splitlines():
            line = line.split("#", 1)[0].strip()
            words = shlex.split(line)
            if len(words) < 2 or words[0] != "ncs-fsm" or words[1] not in ("validate", "chart"):
                continue
            if any(w in (">", "|", "&&", ";") for w in words):
                continue  # not a plain invocation
            cmds.append(words[1:])
    return cmds


def test_readme_commands_run(monkeypatch: pytest.MonkeyPatch,
                             capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(ROOT)
    cmds = _readme_commands()
    assert cmds, "the README shows ncs-fsm validate/chart commands"
    for words in cmds:
        argv = [x for w in words for x in (sorted(glob.glob(w)) if "*" in w else [w])]
        assert main(argv) == 0, (argv, capsys.readouterr().err)
        assert capsys.readouterr().out


def _mentions(doc: str, word: str) -> bool:
    return re.search(rf"`[^`]*\b{re.escape(word)}\b[^`]*`", doc) is not None


def test_chart_format_documents_every_key_and_builtin() -> None:
    doc = (DOCS / "chart-format.md").read_text(encoding="utf-8")
    for section, keys in SECTIONS.items():
        for key in keys:
            assert _mentions(doc, key.name), f"{section}.{key.name}"
        assert all(_mentions(doc, c) for k in keys for c in k.choices)
    names = [*bi.PURE, *bi.RANDOM, *bi.TEMPORAL, *bi.CONSTANTS, "temporalCount", "t", "range"]
    missing = [n for n in names if not re.search(rf"`{re.escape(n)}(\(|`)", doc)]
    assert not missing


def test_diagram_format_documents_every_key_and_block() -> None:
    doc = (DOCS / "diagram-format.md").read_text(encoding="utf-8")
    for key in (*TOP_KEYS, *STAGE_KEYS, "wires"):
        assert _mentions(doc, key), key
    for btype, params in BLOCK_TYPES.items():
        assert _mentions(doc, btype), btype
        for p in params:
            assert _mentions(doc, p), f"{btype}.{p}"


STUDY_EXAMPLES = sorted((DOCS / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", STUDY_EXAMPLES, ids=lambda p: p.name)
def test_study_example_runs(path: Path, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    """Every example study file of docs/studies.md loads and runs. The command line wins over
    the file: its first axis is cut to its first value, the runs, horizon and GA are tiny (and
    the outputs go to a temporary directory), so that the test stays small."""
    from ncs_fsm.sweep.study import load_study

    study = load_study(str(path))
    assert path.name in (DOCS / "studies.md").read_text(encoding="utf-8")
    first = study.axes[0]
    argv = ["sweep", "--study", str(path), "--grid", f"{first.name}={first.values[0]}",
            "--runs", "2", "--horizon", "0.5", "--engine", "batch", "--no-cache", "--json",
            "--out", str(tmp_path)]
    if study.tune is not None:
        argv += ["--tune-pop", "2", "--tune-generations", "1", "--tune-runs", "1"]
    assert main(argv) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    n = 1
    for a in study.axes[1:]:
        n *= len(a.values)
    assert len(doc["points"]) == n and list(doc["axes"]) == [a.name for a in study.axes]
    assert ("tune" in doc) == (study.tune is not None)
    assert list(tmp_path.glob("*.jsonl"))


def test_studies_document_every_study_key() -> None:
    from ncs_fsm.sweep.study import STUDY_KEYS, TUNE_KEYS

    doc = (DOCS / "studies.md").read_text(encoding="utf-8")
    missing = [k.name for k in (*STUDY_KEYS, *TUNE_KEYS) if not _mentions(doc, k.name)]
    assert not missing
