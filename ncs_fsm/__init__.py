"""ncs_fsm: declarative Stateflow-like network charts for networked control loops."""

from .chart.loader import load_chart, load_chart_text
from .engine.instance import ChartInstance, CompiledChart, TickRecord
from .packets import Packet, PacketFrame

__version__ = "0.1.0"

__all__ = [
    "ChartInstance", "CompiledChart", "Packet", "PacketFrame", "TickRecord", "load_chart",
    "load_chart_text", "__version__",
]
