"""From a :class:`DiagramSpec` to runnable blocks: parameters resolved, links expanded into their
chain of chart blocks (with a rate-transition collector where the rate drops), every wire and
port checked, and the execution order sorted from direct-feedthrough dependencies."""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..blocks.base import Block, PortKind, SampleTime, check_protocol
from ..blocks.basic import Collect, Packetize, Step, Sum, Unpack, Wire
from ..blocks.chartblock import ChartBlock
from ..blocks.control import CostBlock, PIBlock, PlantBlock
from ..blocks.lti import TransferFunction
from ..blocks.probe import LinkProbe
from ..engine.instance import CompiledChart
from ..errors import Diagnostic, LoadError, ParameterError, did_you_mean, limit_exceeded
from .file import BLOCK_TYPES, BlockSpec, DiagramSpec, StageSpec, shown
from .params import ParamBinder
from .values import (
    MAX_HORIZON_STEPS,
    TOL,
    ChartCache,
    base_step_of,
    flag,
    horizon_ticks,
    like,
    number_problem,
    sample_times,
    seconds,
)

_flag, _like = flag, like  # their former names


@dataclass
class Diagram:
    """A built diagram: blocks in execution order and the signal table layout."""

    spec: DiagramSpec
    base_step: float
    horizon: float
    ticks: int
    blocks: list[Block]
    n_signals: int
    log: list[tuple[str, int, str]]  # (name, signal id, port kind)
    probes: dict[str, LinkProbe]
    links: dict[str, tuple[str, ...]]  # link -> its chart block names
    cost: CostBlock | None
    params: dict[str, Any]
    engine: str
    network: bool
    charts: dict[str, ChartBlock] = field(default_factory=dict)

    def set_engine(self, engine: str) -> Diagram:
        """This diagram on ``engine`` from its next run on, as if it had been built with it
        (the engine is only read when a run starts): a job that decides its engine after the
        build need not build again. Returns ``self``."""
        self.engine = engine
        for b in self.blocks:
            if isinstance(b, ChartBlock):
                b.engine = engine
        return self


class _Builder(ParamBinder):
    def __init__(self, spec: DiagramSpec, params: dict[str, Any], block_sets: dict[str, Any],
                 network: bool, engine: str, cache: ChartCache | None = None,
                 overridden: frozenset[str] = frozenset()):
        self.spec, self.params, self.block_sets = spec, params, block_sets
        self.network, self.engine = network, engine
        self.cache = cache or ChartCache()
        self.overridden = overridden  # diagram parameters given a value by an override
        self.from_override: dict[tuple[str, str], Any] = {}  # (block, key) -> override given
        self.set_names: list[str] = []  # every block.param an override may name (did you mean)
        self.diags: list[Diagnostic] = []
        self.blocks: dict[str, Block] = {}
        self.order_hint: list[str] = []
        self.inputs_of: dict[tuple[str, str], list[tuple[str, str]]] = {}  # external -> internal
        self.output_of: dict[tuple[str, str], tuple[str, str]] = {}  # external -> internal
        self.bind: dict[tuple[str, str], tuple[str, str]] = {}  # (dst, port) <- (src, port)
        self.bind_line: dict[tuple[str, str], int] = {}
        self.compiled: dict[str, CompiledChart] = {}
        self.probes: dict[str, LinkProbe] = {}
        self.links: dict[str, tuple[str, ...]] = {}
        self.probe_stages: dict[str, list[str]] = {}
        self.mismatches: list[tuple[int, str, float]] = []  # (line, place, s) not a whole h

    def ticks_of(self, seconds: float, h: float, line: int, place: str, zero_ok: bool) -> int:
        x = seconds / h
        if not math.isfinite(x):
            self.err(line, place, f"{seconds:g} s is too many base steps ({h:g} s)")
            return 1
        n = round(x)
        if abs(x - n) > TOL * max(1.0, abs(x)) or n < (0 if zero_ok else 1):
            self.err(line, place, f"rate mismatch: {seconds} s is not a whole number of base "
                                  f"steps ({h:g} s)")
            self.mismatches.append((line, place, seconds))
            return max(1, n)
        return int(n)

    # -------------------------------------------------------------- blocks
    def make(self, b: BlockSpec, h: float) -> None:
        before = len(self.diags)
        p = self.bparams(b)
        place = f"blocks.{b.name}"
        if len(self.diags) > before:  # an unknown $param: already reported, once
            return
        x = self.numbers(b, p)
        if x is None:
            return
        try:
            if b.type == "step":
                self.add(Step(b.name, self.ticks_of(x["time"], h, b.line_of("time"),
                                                    f"{place}.time", True),
                              x["initial"], x["final"]))
            elif b.type == "sum":
                signs = str(p["signs"])
                if not signs or set(signs) - {"+", "-"}:
                    self.err(b.line_of("signs"), f"{place}.signs", "signs must be like '+-'")
                    return
                self.add(Sum(b.name, signs))
            elif b.type == "pi":
                form = p["form"]
                if form not in ("continuous", "discrete"):
                    self.err(b.line_of("form"), f"{place}.form", f"form '{form}' is not "
                             "allowed; allowed: continuous, discrete")
                    return
                self.add(PIBlock(b.name, x["kp"], x["ki"], form, x["period"]))
            elif b.type == "plant":
                if x["dead_time"] / h > MAX_HORIZON_STEPS:
                    self.bad(b, "dead_time", limit_exceeded(
                        "max_horizon_steps", MAX_HORIZON_STEPS,
                        f"a dead time of {x['dead_time']:g} s is more base steps ({h:g} s)"))
                    return
                with warnings.catch_warnings():
                    # scipy's BadCoefficients, numpy's overflow: the plant would be meaningless
                    warnings.simplefilter("error")
                    try:
                        tf = TransferFunction(tuple(float(v) for v in p["num"]),
                                              tuple(float(v) for v in p["den"]), x["dead_time"])
                        blk = PlantBlock(b.name, tf, flag(p["allow_rounding"], "allow_rounding"))
                        blk.prepare(h)
                    except Warning as w:
                        self.err(b.line_of("num"), f"{place}.num", "this transfer function "
                                 f"cannot be discretised at a {h:g} s step: {w}".rstrip("."))
                        return
                    except ValueError as exc:
                        if "dead time" not in str(exc) and "dead_time" not in str(exc):
                            raise
                        self.err(b.line_of("dead_time"), f"{place}.dead_time",
                                 str(exc).split("; ")[0].rstrip(".")
                                 + "; set 'allow_rounding: true' in the block to round it")
                        self.mismatches.append((b.line_of("dead_time"), f"{place}.dead_time",
                                                x["dead_time"]))
                        return
                self.add(blk)
            elif b.type == "packetize":
                self.add(Packetize(b.name, self.ticks_of(x["period"], h, b.line_of("period"),
                                                         f"{place}.period", False),
                                   self.ticks_of(x["offset"], h, b.line_of("offset"),
                                                 f"{place}.offset", True)))
            elif b.type == "unpack":
                self.add(Unpack(b.name, x["initial"]))
            elif b.type == "cost":
                self.add(CostBlock(b.name, x["w1"], x["w2"], self.horizon))
            elif b.type == "chart":
                if not isinstance(p["file"], str):
                    self.bad(b, "file", f"expected a chart file, got {shown(p['file'])}")
                    return
                self.chart_block(b.name, p["file"], p["set"], p["sample_time"] or None, b.line,
                                 place, h, b.param_lines)
            elif b.type == "link":
                self.link(b, p, h)
        except ParameterError:
            raise  # an override's, naming the option
        except (TypeError, ValueError, OverflowError) as exc:
            self.err(b.line, place, f"bad parameter: {exc}")

    def add(self, block: Block) -> None:
        self.blocks[block.name] = block
        self.order_hint.append(block.name)

    def chart(self, path: str) -> CompiledChart:
        if path not in self.compiled:
            self.compiled[path] = CompiledChart(self.cache.load(path))
        return self.compiled[path]

    def chart_block(self, name: str, path: str, sets: Mapping[str, Any], sample_time: Any,
                    line: int, place: str, h: float,
                    lines: tuple[tuple[str, int], ...] = ()) -> ChartBlock | None:
        try:
            compiled = self.chart(path)
        except LoadError as exc:
            self.diags.extend(exc.diagnostics)
            return None
        checked = self.chart_sets(name, compiled, sets, dict(lines), line, place)
        if checked is None:
            return None
        st = compiled.model.sample_time if sample_time is None else \
            self.value(sample_time, line, f"{place}.sample_time")
        if sample_time is not None:
            problem = number_problem("period", st)
            if problem:
                self.err(line, f"{place}.sample_time", problem + self.note(sample_time))
                return None
            from dataclasses import replace
            compiled = CompiledChart(replace(compiled.model, sample_time=float(st)))
        period = self.ticks_of(float(st), h, line, f"{place}.sample_time", False)
        try:
            blk = ChartBlock(name, compiled, checked, period, engine=self.engine)
        except ParameterError as exc:
            self.err(line, f"{place}.set", str(exc))
            return None
        except ValueError as exc:
            self.err(line, place, str(exc))
            return None
        self.add(blk)
        return blk

    def link(self, b: BlockSpec, p: dict[str, Any], h: float) -> None:
        place = f"blocks.{b.name}"
        if not (self.network and flag(p["network"], "network")):
            self.add(Wire(b.name))
            self.inputs_of[(b.name, "in")] = [(b.name, "in")]
            self.output_of[(b.name, "out")] = (b.name, "out")
            return
        stages: list[tuple[StageSpec, ChartBlock]] = []
        for i, st in enumerate(b.stages):
            blk = self.chart_block(f"{b.name}.{st.name}", st.chart, dict(st.sets),
                                   st.sample_time, st.line, f"{place}.charts[{i}]", h,
                                   st.set_lines)
            if blk is None:
                return
            for port, out in ((st.input, False), (st.output, True)):
                pt = blk.port(port, out)
                if pt is None or pt.kind not in ("packet", "frame", "message"):
                    what = "output" if out else "input"
                    names = [q.name for q in (blk.outputs if out else blk.inputs)
                             if q.kind in ("packet", "frame")]
                    self.err(st.line, f"{place}.charts[{i}]", f"chart '{st.name}' has no packet "
                             f"{what} '{port}'" + did_you_mean(port, names))
                    return
            stages.append((st, blk))
        self.links[b.name] = tuple(blk.name for _, blk in stages)
        first_st, first = stages[0]
        self.inputs_of[(b.name, "in")] = [(first.name, first_st.input)]
        for (st_a, a), (st_b, bb) in zip(stages, stages[1:], strict=False):
            self.chain(a, st_a.output, bb, st_b.input, st_b.line, place)
        last_st, last = stages[-1]
        self.output_of[(b.name, "out")] = (last.name, last_st.output)
        kinds: list[PortKind] = []
        widths: list[int] = []
        for st, blk in stages:
            out_port = blk.port(st.output, True)
            assert out_port is not None
            kinds.append(out_port.kind)
            widths.append(out_port.width)
        probe = LinkProbe(f"{b.name}.probe", tuple(st.name for st, _ in stages), tuple(kinds),
                          tuple(widths), self.ticks + 2, max_delay=self.ticks + 1)
        self.add(probe)
        self.probe_stages[probe.name] = [blk.name for _, blk in stages]
        self.probes[b.name] = probe
        self.inputs_of[(b.name, "in")].append((probe.name, "src"))
        for i, (st, blk) in enumerate(stages):
            self.bind[(probe.name, f"s{i}")] = (blk.name, st.output)

    def chain(self, a: ChartBlock, a_port: str, b: ChartBlock, b_port: str, line: int,
              place: str) -> None:
        pa, pb = a.port(a_port, True), b.port(b_port, False)
        assert pa is not None and pb is not None
        ta, tb = a.sample.period or 1, b.sample.period or 1
        if tb == ta and (pa.kind == pb.kind and pa.width == pb.width or pb.kind == "message"
                         and pa.kind in ("packet", "frame")):
            self.bind[(b.name, b_port)] = (a.name, a_port)
            return
        if tb < ta or tb % ta or pb.kind != "frame":
            self.err(line, place, f"rate mismatch: '{a.name}.{a_port}' ({pa.kind}, every {ta} "
                     f"ticks) cannot feed '{b.name}.{b_port}' ({pb.kind}, every {tb} ticks): a "
                     "slower stage needs a packet-array (frame) input")
            return
        col = Collect(f"{b.name}.collect", pa.kind, pa.width, pb.width, a.sample.period,
                      a.sample.offset, tb, b.sample.offset)
        self.add(col)
        self.bind[(col.name, "in")] = (a.name, a_port)
        self.bind[(b.name, b_port)] = (col.name, "out")

    # --------------------------------------------------------------- wires
    extra_names: set[str] = set()

    def wire_all(self) -> None:
        names = sorted({b.name for b in self.spec.blocks} | self.extra_names)
        for w in self.spec.wires:
            place = f"wires: {w.src}.{w.src_port} -> {w.dst}.{w.dst_port}"
            src = self.resolve_out(w.src, w.src_port, w.line, place, names)
            dsts = self.resolve_in(w.dst, w.dst_port, w.line, place, names)
            if src is None or dsts is None:
                continue
            for d in dsts:
                if d in self.bind:
                    self.err(w.line, place, f"input '{w.dst}.{w.dst_port}' is wired twice "
                             f"(first at line {self.bind_line.get(d, 0)})")
                    continue
                self.bind[d] = src
                self.bind_line[d] = w.line

    def spec_block(self, name: str, line: int, place: str, names: list[str]) -> bool:
        if name not in names:
            self.err(line, place, f"unknown block '{name}'" + did_you_mean(name, names))
            return False
        return True

    def resolve_out(self, blk: str, port: str, line: int, place: str,
                    names: list[str]) -> tuple[str, str] | None:
        if not self.spec_block(blk, line, place, names):
            return None
        if (blk, port) in self.output_of:
            return self.output_of[(blk, port)]
        b = self.blocks.get(blk)
        if b is None:
            return None  # its own error was reported
        if b.port(port, True) is None:
            outs = [p.name for p in b.outputs] or ["(none)"]
            self.err(line, place,
                     f"block '{blk}' has no output '{port}'" + did_you_mean(port, outs))
            return None
        return (blk, port)

    def resolve_in(self, blk: str, port: str, line: int, place: str,
                   names: list[str]) -> list[tuple[str, str]] | None:
        if not self.spec_block(blk, line, place, names):
            return None
        if (blk, port) in self.inputs_of:
            return self.inputs_of[(blk, port)]
        b = self.blocks.get(blk)
        if b is None:
            return None
        if b.port(port, False) is None:
            ins = [p.name for p in b.inputs] or ["(none)"]
            self.err(line, place, f"block '{blk}' has no input '{port}'" + did_you_mean(port, ins))
            return None
        return [(blk, port)]

    def check_ports(self) -> None:
        for b in self.blocks.values():
            for p in b.inputs:
                src = self.bind.get((b.name, p.name))
                ext = b.name.split(".")[0] if b.name not in self.extra_names else b.name
                line = self.spec.block(ext).line if ext in {s.name for s in self.spec.blocks} \
                    else 0
                if src is None:
                    self.err(line, f"blocks.{ext}", f"input '{b.name}.{p.name}' is not connected")
                    continue
                sb = self.blocks[src[0]]
                sp = sb.port(src[1], True)
                assert sp is not None
                if p.kind == "message":  # an input message (blocks/chartblock_messages.py)
                    problem = message_wire(sb, sp, b)
                    if problem:
                        self.err(self.bind_line.get((b.name, p.name), line), f"blocks.{ext}",
                                 f"'{src[0]}.{src[1]}' cannot feed '{b.name}.{p.name}': "
                                 + problem)
                elif sp.kind != p.kind or (p.kind == "frame" and sp.width != p.width):
                    self.err(self.bind_line.get((b.name, p.name), line), f"blocks.{ext}",
                             f"'{src[0]}.{src[1]}' is a {sp.kind} signal but "
                             f"'{b.name}.{p.name}' takes a {p.kind}"
                             + (f" of width {p.width}" if p.kind == "frame" else ""))
                elif p.kind in ("packet", "frame") and isinstance(b, ChartBlock) and \
                        isinstance(sb, ChartBlock) and (b.sample.period or 1) > \
                        (sb.sample.period or 1):
                    self.err(self.bind_line.get((b.name, p.name), line), f"blocks.{ext}",
                             f"rate mismatch: '{src[0]}.{src[1]}' is faster than "
                             f"'{b.name}.{p.name}'; packets between its steps would be lost "
                             "(put both in a link, which adds a collector)")

    # --------------------------------------------------------------- order
    def sort(self) -> list[Block]:
        deps: dict[str, set[str]] = {n: set() for n in self.blocks}
        for (dst, port), (src, _) in self.bind.items():
            if port in self.blocks[dst].feedthrough:
                deps[dst].add(src)
        order: list[str] = []
        done: set[str] = set()
        pending = list(self.order_hint)
        while pending:
            for n in pending:
                if deps[n] <= done:
                    order.append(n)
                    done.add(n)
                    pending.remove(n)
                    break
            else:
                cycle = _find_cycle({n: deps[n] - done for n in pending})
                self.err(0, "wires", "algebraic loop: " + " -> ".join(cycle) + "; break it with "
                         "a block that has no direct feedthrough (a plant with dead time, a "
                         "packetizer, ...)")
                return []
        return [self.blocks[n] for n in order]

    horizon: float = 30.0
    ticks: int = 0


def message_wire(src: Block, port: Any, dst: Block) -> str | None:
    """Why the output ``port`` of ``src`` cannot feed an input message of chart block ``dst``
    (design events-junctions-messages.md 11.2), or None."""
    if port.kind not in ("packet", "frame"):
        return f"an input message takes packets (a packet or frame signal), not a {port.kind}"
    ta, tb = src.sample.period or 1, dst.sample.period or 1
    if tb > ta:
        return ("the receiver is slower: the messages of the sender's hits in between would be "
                "lost (run both at one rate)")
    if tb != ta and not port.hit:
        return ("the receiver is faster and the signal has no hit stamp (only output messages "
                "carry one): it would enqueue a held packet again (run both at one rate)")
    return None


def _find_cycle(deps: dict[str, set[str]]) -> list[str]:
    start = sorted(deps)[0]
    path, seen = [start], {start}
    while True:
        nxt = sorted(deps[path[-1]])[0]
        if nxt in seen:
            return path[path.index(nxt):] + [nxt]
        path.append(nxt)
        seen.add(nxt)


def build(spec: DiagramSpec, overrides: Mapping[str, Any] | None = None, *,
          network: bool = True, engine: str = "interpreted", base_step: float | None = None,
          horizon: float | None = None, extra: Mapping[str, Block] | None = None) -> Diagram:
    """Build a diagram; ``overrides`` set diagram parameters (``kp``) or block parameters
    (``plant.dead_time``, ``sc.packet_drop.p``). ``extra`` adds ready-made blocks by name (the
    test-bed's network endpoints); wires of the spec may name them like any other block."""
    params = dict(spec.parameters)
    block_sets: dict[str, Any] = {}
    for k, v in (overrides or {}).items():
        if "." in k:
            block_sets[k] = v
        elif k in params:
            params[k] = like(params[k], v, k)
        else:
            raise ParameterError(f"diagram '{spec.name}' has no parameter '{k}'"
                                 + did_you_mean(k, list(params)))
    cache = ChartCache()
    if base_step is not None:
        h = seconds("base_step", base_step, spec.file, 0)
    else:
        h = base_step_of(spec, sample_times(spec, params, cache))
        if not (h > 0 and math.isfinite(h)):
            raise LoadError([Diagnostic(spec.file, spec.base_step_line, "base_step", "no base "
                             "step divides the sample times; give base_step")])
    bld = _Builder(spec, params, block_sets, network, engine, cache,
                   frozenset(k for k in (overrides or {}) if "." not in k))
    bld.horizon = seconds("horizon", horizon, spec.file, 0) if horizon is not None else \
        seconds("horizon", spec.horizon, spec.file, spec.horizon_line)
    bld.ticks = horizon_ticks(spec, h, bld.horizon, horizon is None)
    for b in spec.blocks:
        bld.make(b, h)
    for extra_block in (extra or {}).values():
        bld.add(extra_block)
    bld.extra_names = set(extra or ())
    if bld.block_sets and not bld.diags:
        key = sorted(bld.block_sets)[0]
        raise ParameterError(f"--set {key}: no such block parameter" + did_you_mean(
            key, bld.set_names or [f"{b.name}.{k}" for b in spec.blocks
                                   for k in BLOCK_TYPES[b.type]]))
    if not bld.diags:
        bld.wire_all()
    if not bld.diags:
        bld.check_ports()
    if not bld.diags:
        for probe in bld.probes.values():
            feeder = bld.bind[(probe.name, "src")][0]
            producers = [feeder, *bld.probe_stages[probe.name]]
            probe.rates = tuple(bld.blocks[n].sample for n in producers)
    order = bld.sort() if not bld.diags else []
    if base_step is not None and bld.diags and len(bld.mismatches) == len(bld.diags):
        # one cause, the base step given: one line naming it, not a line per block
        line, place, secs = min(bld.mismatches)
        more = len(bld.mismatches) - 1
        raise ParameterError(f"base_step: {h:g} s is not a divisor of every sample time: "
                             f"{place} ({os.path.basename(spec.file)}:{line}) is {secs:g} s"
                             + (f", and {more} more" if more else ""))
    if bld.diags:
        raise LoadError(sorted(bld.diags, key=lambda d: d.line))
    sids: dict[tuple[str, str], int] = {}
    for blk in order:
        check_protocol(blk)
        for p in blk.outputs:
            sids[(blk.name, p.name)] = len(sids)
    for blk in order:
        blk.out_ids = tuple(sids[(blk.name, p.name)] for p in blk.outputs)
        blk.in_ids = tuple(sids[bld.bind[(blk.name, p.name)]] for p in blk.inputs)
    log: list[tuple[str, int, str]] = []
    for name, blk_name, port_name, line in spec.log:
        src = bld.output_of.get((blk_name, port_name), (blk_name, port_name))
        if src not in sids:
            raise LoadError([Diagnostic(spec.file, line, f"log.{name}",
                                        f"no output '{blk_name}.{port_name}' to log")])
        out = bld.blocks[src[0]].port(src[1], True)
        assert out is not None
        if out.kind not in ("value", "packet"):
            raise LoadError([Diagnostic(spec.file, line, f"log.{name}",
                                        f"'{blk_name}.{port_name}' is a {out.kind} signal; only "
                                        "value and packet signals can be logged")])
        log.append((name, sids[src], out.kind))
    costs = [b for b in order if isinstance(b, CostBlock)]
    return Diagram(spec, h, bld.horizon, bld.ticks, order, len(sids), log, bld.probes,
                   bld.links, costs[0] if costs else None, params, engine, network,
                   {b.name: b for b in order if isinstance(b, ChartBlock)})


def sample_summary(d: Diagram) -> list[tuple[str, str]]:
    return [(b.name, b.sample.describe(d.base_step)) for b in d.blocks]


__all__ = ["Diagram", "build", "base_step_of", "SampleTime"]
