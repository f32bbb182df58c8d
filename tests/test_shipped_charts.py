"""Every chart file shipped in charts/ loads cleanly, instantiates with defaults and runs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from conftest import PAPER_CHARTS, SHIPPED_CHARTS, is_chart_file, packet

from ncs_fsm.chart.loader import load_chart
from ncs_fsm.chart.model import ChartModel, DataDecl
from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.packets import Packet, PacketFrame


def test_the_paper_charts_are_shipped() -> None:
    names = {p.stem for p in SHIPPED_CHARTS}
    assert set(PAPER_CHARTS) <= names


def test_chart_file_detection(tmp_path: Path) -> None:
    chart = tmp_path / "c.yaml"
    chart.write_text("# a chart\nchart: c\nsample_time: 0.1\n", encoding="utf-8")
    diagram = tmp_path / "d.yaml"
    diagram.write_text("diagram: d\nblocks:\n  net: {chart: c.yaml}\n", encoding="utf-8")
    assert is_chart_file(chart) and not is_chart_file(diagram)


def _size(d: DataDecl, params: dict[str, Any]) -> int:
    return d.size if isinstance(d.size, int) else int(params[str(d.size)])


def _inputs(model: ChartModel, params: dict[str, Any], k: int) -> dict[str, Any]:
    """Some input for tick ``k``: a fresh packet every third tick, numbers elsewhere."""
    out: dict[str, Any] = {}
    for d in model.inputs:
        if d.dtype == "packet":
            p = packet(k, stamp=k * model.sample_time) if k % 3 == 0 else Packet()
            if d.is_array:
                f = PacketFrame.empty(_size(d, params))
                f.value[0], f.stamp[0], f.seq[0], f.valid[0] = p
                out[d.name] = f
            else:
                out[d.name] = p
        elif d.dtype == "enum":
            out[d.name] = 0  # enum inputs are written as the member's index
        else:
            v = {"double": float(k % 7), "int": k % 7, "bool": k % 2 == 0}[d.dtype]
            out[d.name] = np.full(_size(d, params), v) if d.is_array else v
    return out


def test_loads_without_errors_or_warnings(shipped_chart: Path) -> None:
    model = load_chart(str(shipped_chart))
    assert model.warnings == ()
    assert model.sample_time > 0 and model.states


def test_runs_200_ticks_with_defaults(shipped_chart: Path) -> None:
    model = load_chart(str(shipped_chart))
    idle = ChartInstance(model, seed=1)
    for _ in range(200):
        idle.step()
    assert idle.tick_count == 200 and idle.state is not None
    busy = ChartInstance(model, seed=1)
    for k in range(200):
        outs = busy.step(_inputs(model, busy.params, k))
    assert busy.tick_count == 200
    assert set(outs) == {d.name for d in model.outputs}


def test_defaults_can_be_set_explicitly(shipped_chart: Path) -> None:
    model = load_chart(str(shipped_chart))
    defaults = {d.name: d.initial for d in model.parameters}
    a = ChartInstance(model, seed=3)
    b = ChartInstance(model, params=defaults, seed=3)
    assert a.params == b.params
    for k in range(50):
        oa, ob = a.step(_inputs(model, a.params, k)), b.step(_inputs(model, b.params, k))
        assert repr(oa) == repr(ob)
