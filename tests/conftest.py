"""Shared fixtures and helpers for the chart, loader and engine tests.

``SHIPPED_CHARTS`` lists the chart files under ``charts/`` (YAML files with a top-level ``chart:``
key; block diagrams live there too and are left out). Helpers build packets and packet frames,
load inline chart texts and make instances of the shipped charts.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ncs_fsm.chart.loader import load_chart, load_chart_text
from ncs_fsm.chart.model import ChartModel
from ncs_fsm.engine.instance import ChartInstance, CompiledChart
from ncs_fsm.errors import LoadError
from ncs_fsm.packets import Packet, PacketFrame

ROOT = Path(__file__).resolve().parent.parent
CHARTS_DIR = ROOT / "charts"
PAPER_CHARTS = ("packet_drop", "random_delay", "ooo_removal")

_TOP_CHART_KEY = re.compile(r"^chart\s*:", re.MULTILINE)


def is_chart_file(path: Path) -> bool:
    """True for a YAML file with a top-level ``chart:`` key (not a diagram file)."""
    return bool(_TOP_CHART_KEY.search(path.read_text(encoding="utf-8")))


def shipped_charts() -> list[Path]:
    files = sorted([*CHARTS_DIR.glob("*.yaml"), *CHARTS_DIR.glob("*.yml")])
    return [p for p in files if is_chart_file(p)]


SHIPPED_CHARTS: list[Path] = shipped_charts()


@pytest.fixture(params=SHIPPED_CHARTS, ids=lambda p: p.name)
def shipped_chart(request: pytest.FixtureRequest) -> Path:
    """Each chart file shipped in charts/, one test per file."""
    path: Path = request.param
    return path


# ------------------------------------------------------------------ charts
def chart_path(name: str) -> str:
    return str(CHARTS_DIR / f"{name}.yaml")


@cache
def compiled(name: str) -> CompiledChart:
    """The compiled paper chart ``name`` (shared by instances, as in a real run)."""
    return CompiledChart(load_chart(chart_path(name)))


def instance(name: str, seed: int = 0, **params: Any) -> ChartInstance:
    """A fresh instance of the shipped chart ``name`` with parameter overrides."""
    return ChartInstance(compiled(name), params=params or None, seed=seed)


def load_text(text: str) -> ChartModel:
    """Load an inline chart text as file ``x.yaml``."""
    return load_chart_text(text, "x.yaml")


def load_errors(text: str) -> list[str]:
    """The messages of the LoadError an inline chart text must raise (``x.yaml``)."""
    with pytest.raises(LoadError) as info:
        load_chart_text(text, "x.yaml")
    return [str(d) for d in info.value.diagnostics]


# ----------------------------------------------------------------- packets
def packet(seq: int, stamp: float | None = None, value: float | None = None,
           valid: bool = True) -> Packet:
    """A packet with sequence number ``seq``; stamp and value default to ``seq``-derived values."""
    return Packet(float(seq if value is None else value),
                  float(seq * 0.1 if stamp is None else stamp), int(seq), bool(valid))


NO_PACKET = Packet()


def frame(packets: Iterable[Packet], width: int) -> PacketFrame:
    """A frame of ``width`` slots holding ``packets`` in the first slots (the rest empty)."""
    f = PacketFrame.empty(width)
    for i, p in enumerate(packets):
        if i >= width:
            raise ValueError(f"{i + 1} packets do not fit a frame of {width}")
        f.value[i], f.stamp[i], f.seq[i], f.valid[i] = p.value, p.stamp, p.seq, p.valid
    return f


def same_packet(a: Packet, b: Packet) -> bool:
    """Field-by-field equality with exact float comparison."""
    return (a.valid == b.valid and a.seq == b.seq
            and np.float64(a.value).tobytes() == np.float64(b.value).tobytes()
            and np.float64(a.stamp).tobytes() == np.float64(b.stamp).tobytes())
