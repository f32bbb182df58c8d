"""Per-tick cost of each paper chart in the interpreted engine, side by side with a bare
``transitions.Machine`` self-transition (the floor of doing anything per tick with transitions).

Run: python bench/chart_tick.py [--ticks N] [--repeats R]
Prints the median over R repeats of the time per tick, and each chart's ratio to the bare
self-transition. Inputs are the ones each chart sees in the paper loop: the held sensor packet,
a new one every 10 ticks, for packet_drop; the packets packet_drop passes for random_delay; and
for ooo_removal the frames of packets random_delay delivered between two of its steps (made by
running the two charts upstream with the paper's settings, seed 1).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from transitions import Machine

from ncs_fsm.chart.loader import load_chart
from ncs_fsm.engine.instance import ChartInstance, CompiledChart
from ncs_fsm.packets import Packet, PacketFrame

CHARTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "charts")


def bare_machine(ticks: int) -> float:
    class Model:
        pass

    m = Model()
    machine = Machine(model=m, states=["A"], initial="A", auto_transitions=False)
    machine.add_transition("tick", "A", "A")
    trigger = machine.events["tick"].trigger
    t0 = time.perf_counter()
    for _ in range(ticks):
        trigger(m)
    return (time.perf_counter() - t0) / ticks


def upstream(ticks: int) -> tuple[list[dict], list[dict]]:
    """Inputs of random_delay and of ooo_removal in the paper loop, from the real upstream
    charts fed with the sensor's held packet (a new one every 10 ticks)."""
    drop = ChartInstance(CompiledChart(load_chart(os.path.join(CHARTS, "packet_drop.yaml"))),
                         seed=1)
    delay = ChartInstance(CompiledChart(load_chart(os.path.join(CHARTS, "random_delay.yaml"))),
                          seed=1)
    to_delay: list[dict] = []
    frames: list[dict] = []
    pending: list[Packet] = []
    for k in range(ticks):
        seq = k // 10
        out = drop.step({"inp": Packet(float(seq), seq * 0.1, seq, True)})["out"]
        to_delay.append({"inp": out})
        pending.extend(delay.step({"inp": out})["out"].packets())
        if k % 10 == 0:
            f = PacketFrame.empty(8)
            for j, p in enumerate(pending[:8]):
                f.value[j], f.stamp[j], f.seq[j], f.valid[j] = p.value, p.stamp, p.seq, True
            frames.append({"inp": f})
            pending = []
    return to_delay, frames


def chart_inputs(name: str, ticks: int) -> list[dict]:
    if name == "ooo_removal":
        return upstream(ticks * 10)[1]
    if name == "random_delay":
        return upstream(ticks)[0]
    return [{"inp": Packet(float(k // 10), (k // 10) * 0.1, k // 10, True)} for k in range(ticks)]


def chart_tick(name: str, ticks: int) -> float:
    compiled = CompiledChart(load_chart(os.path.join(CHARTS, f"{name}.yaml")))
    inst = ChartInstance(compiled, seed=1)
    rows = chart_inputs(name, ticks)
    set_inputs, tick = inst.set_inputs, inst.tick
    t0 = time.perf_counter()
    for row in rows:
        set_inputs(row)
        tick()
    return (time.perf_counter() - t0) / ticks


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    results: dict[str, list[float]] = {"transitions self-transition": [], "packet_drop": [],
                                       "random_delay": [], "ooo_removal": []}
    for _ in range(args.repeats):  # interleaved, so machine load affects all alike
        results["transitions self-transition"].append(bare_machine(args.ticks))
        for name in ("packet_drop", "random_delay", "ooo_removal"):
            n = args.ticks // 10 if name == "ooo_removal" else args.ticks
            results[name].append(chart_tick(name, n))
    base = statistics.median(results["transitions self-transition"])
    print(f"per-tick cost, median of {args.repeats} repeats ({args.ticks} ticks each)")
    for name, vals in results.items():
        med = statistics.median(vals)
        print(f"  {name:30s} {med * 1e6:8.2f} us/tick   ratio to bare self-transition "
              f"{med / base:5.2f}")
    worst = max(statistics.median(v) for k, v in results.items() if k != "transitions "
                "self-transition")
    print(f"worst paper chart / bare self-transition: {worst / base:.2f} (goal <= 2)")


if __name__ == "__main__":
    main()
