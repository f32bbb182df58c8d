"""Split a diagram into the diagrams of the two test-bed nodes (paper section III-C).

The diagram's ``nodes:`` section lists the blocks of each node, e.g. for the paper loop::

    nodes:
      plant: [ref, plant, sensor, ca, u_rx, track, cost]
      controller: [ref, ctrl_err, pi, actuator, sc, y_rx]

Rules (:func:`split`):

* Exactly two nodes.  The master is the node named ``plant`` (else the first listed): it
  runs on its own clock and sends the synchronisation pulse; the other node is the slave.
* Every block is on at least one node; a block listed on both (``ref``) is duplicated --
  each copy computes the same signal, which is only right for blocks without inputs from
  the other node (checked: such a block's inputs must all be local on each node).
* A wire whose ends are on the same node stays in that node.  A wire from node A to node B
  carrying a ``packet`` or ``value`` signal becomes a *cross link*: a ``udp_out`` block in A
  (named ``tx_<block>_<port>``) fed by the source, and a ``udp_in`` block in B
  (``rx_<block>_<port>``) feeding every destination in B of that source.  Links are numbered
  1, 2, ... in wire order; the number is the wire format's link id.  Link charts therefore
  run where the ``nodes:`` list puts them: on the receiving side in the paper loop.
* The cost (``J = w1 ITAE + w2 ISCO``) needs ``y`` from the plant node and ``u`` from the
  controller node.  A cost block whose input comes from the other node gets a zero source
  (``zero_<cost>_<port>``) for it, and a twin cost block of the same name and parameters is
  added to the node that holds the missing source, with local inputs where they exist and
  zeros elsewhere.  The error integrals (IAE, ISE, ITAE) are taken from the node where
  ``r`` and ``y`` are local, ISCO from the node where ``u`` is local; the merge computes
  ``J = w1 * ITAE + w2 * ISCO`` with the same floating-point operations as
  :class:`~ncs_fsm.analysis.cost.CostAccumulator` (whose ITAE does not depend on ``u``, nor
  ISCO on ``e``), so the split J equals the offline J bit for bit.
* Logged signals go to the node of their source block (the master for duplicated blocks).

:func:`build_node` then builds one node's diagram with the ready-made network blocks and
finds the master's *late* blocks: those that depend (through direct feedthrough) on a
``udp_in``.  Within a tick the master computes the others first, sends its packets and the
pulse, waits for the slave's reply, then computes the late blocks -- the offline order
``y_k -> sensor -> sc -> PI -> actuator -> ca -> u_rx`` split at the network.  A master
``udp_out`` among the late blocks (a path master -> slave -> master -> slave within one
tick) cannot be scheduled and is reported.  :class:`PhasedRunner` steps a node diagram in
those phases (``early``, ``late``, ``close`` = log and updates), with the scheduler's own
due lists, so the order of the blocks is the offline order.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from ..blocks.base import Block
from ..diagram.build import Diagram, build
from ..diagram.file import BlockSpec, DiagramSpec, WireSpec
from ..diagram.schedule import Runner
from ..errors import Diagnostic, LoadError
from .netblocks import NET_KINDS, UdpIn, UdpOut, Zeros

MASTER_NAME = "plant"
ERROR_METRICS = ("IAE", "ISE", "ITAE")
EFFORT_METRICS = ("ISCO",)


@dataclass(frozen=True)
class CrossLink:
    """A signal sent from one node to the other as UDP DATA messages."""

    link_id: int
    src_node: str
    src: tuple[str, str]  # (block, port) on the sending node
    dst_node: str
    dsts: tuple[tuple[str, str], ...]  # (block, port) inputs on the receiving node
    kind: str  # "packet" or "value"

    @property
    def tx_block(self) -> str:
        return f"tx_{self.src[0]}_{self.src[1]}"

    @property
    def rx_block(self) -> str:
        return f"rx_{self.src[0]}_{self.src[1]}"

    @property
    def label(self) -> str:
        return f"{self.src[0]}.{self.src[1]}"


@dataclass(frozen=True)
class NodePlan:
    """One node: its diagram spec (blocks, wires, log) and its network edges."""

    name: str
    master: bool
    spec: DiagramSpec
    tx: tuple[CrossLink, ...]
    rx: tuple[CrossLink, ...]
    zeros: tuple[tuple[str, str, int], ...]  # (block name, kind, width)
    log: tuple[str, ...]
    cost: str | None  # name of the cost block on this node
    cost_metrics: tuple[str, ...]  # the cost integrals this node is authoritative for


@dataclass(frozen=True)
class SplitPlan:
    spec: DiagramSpec
    master: NodePlan
    slave: NodePlan
    links: tuple[CrossLink, ...]
    base_step: float
    horizon: float
    params: dict[str, Any]

    def node(self, name: str) -> NodePlan:
        for n in (self.master, self.slave):
            if n.name == name or (name == "master" and n.master) or \
                    (name == "slave" and not n.master):
                return n
        raise KeyError(f"no node '{name}' (nodes: {self.master.name}, {self.slave.name})")

    @property
    def log_names(self) -> tuple[str, ...]:
        return tuple(n for n, _, _, _ in self.spec.log)


@dataclass
class NodeDiagram:
    """A built node diagram with its network blocks and the master's late blocks."""

    plan: NodePlan
    diagram: Diagram
    tx: dict[int, UdpOut]
    rx: dict[int, UdpIn]
    late: frozenset[str]


def _err(spec: DiagramSpec, line: int, place: str, msg: str) -> LoadError:
    return LoadError([Diagnostic(spec.file, line, place, msg)])


def _port_kind(d: Diagram, spec: DiagramSpec, block: str, port: str) -> tuple[str, int]:
    """Kind and width of output ``block.port`` in the full built diagram ``d``."""
    bs = spec.block(block)
    name, pname = block, port
    if bs.type == "link" and block in d.links:
        stage = bs.stages[-1]
        name, pname = f"{block}.{stage.name}", stage.output
    for b in d.blocks:
        if b.name == name:
            p = b.port(pname, True)
            if p is not None:
                return p.kind, p.width
    raise KeyError(f"{block}.{port}")


def split(spec: DiagramSpec, overrides: Mapping[str, Any] | None = None, *,
          network: bool = True, horizon: float | None = None,
          base_step: float | None = None) -> SplitPlan:
    """Plan the two node diagrams of ``spec`` (see the module docstring); raises LoadError."""
    full = build(spec, overrides, network=network, base_step=base_step, horizon=horizon)
    if len(spec.nodes) != 2:
        line = spec.nodes[0][2] if spec.nodes else 0
        raise _err(spec, line, "nodes", "the test-bed needs a 'nodes:' section with exactly "
                   f"two nodes (found {len(spec.nodes)})")
    names = [n for n, _, _ in spec.nodes]
    mi = names.index(MASTER_NAME) if MASTER_NAME in names else 0
    master, slave = names[mi], names[1 - mi]
    members = {n: list(dict.fromkeys(bl)) for n, bl, _ in spec.nodes}
    home = {n: set(bl) for n, bl in members.items()}
    for b in spec.blocks:
        if not any(b.name in s for s in home.values()):
            raise _err(spec, b.line, "nodes", f"block '{b.name}' is on no node; add it to "
                       f"'{master}' or '{slave}'")
    wires: dict[str, list[WireSpec]] = {master: [], slave: []}
    cross: dict[tuple[str, str, str], list[tuple[str, str]]] = {}
    cross_line: dict[tuple[str, str, str], int] = {}
    zeros: dict[str, list[tuple[str, str, int]]] = {master: [], slave: []}
    cost_in: dict[str, dict[str, dict[str, bool]]] = {}  # cost -> node -> port -> local
    costs = {b.name: b for b in spec.blocks if b.type == "cost"}
    for w in spec.wires:
        for node in (master, slave):
            if w.dst not in home[node]:
                continue
            other = slave if node == master else master
            if w.src in home[node]:
                wires[node].append(w)
                if w.dst in costs:
                    cost_in.setdefault(w.dst, {}).setdefault(node, {})[w.dst_port] = True
                continue
            kind, width = _port_kind(full, spec, w.src, w.src_port)
            place = f"wires: {w.src}.{w.src_port} -> {w.dst}.{w.dst_port}"
            if w.dst in costs:
                cost_in.setdefault(w.dst, {}).setdefault(node, {})[w.dst_port] = False
                z = f"zero_{w.dst}_{w.dst_port}"
                zeros[node].append((z, "dense" if kind == "dense" else "value", width))
                wires[node].append(WireSpec(z, "out", w.dst, w.dst_port, w.line))
                continue
            if kind not in NET_KINDS:
                raise _err(spec, w.line, place, f"this wire crosses from node '{other}' to "
                           f"'{node}' but carries a {kind} signal; only packet and value "
                           "signals can cross nodes")
            if w.dst in home[other]:
                raise _err(spec, w.line, place, f"block '{w.dst}' is on both nodes but its "
                           "input comes from one of them only")
            key = (w.src, w.src_port, node)
            cross.setdefault(key, []).append((w.dst, w.dst_port))
            cross_line.setdefault(key, w.line)
    links = []
    for i, ((src, port, dst_node), dsts) in enumerate(cross.items(), start=1):
        kind, _ = _port_kind(full, spec, src, port)
        src_node = slave if dst_node == master else master
        links.append(CrossLink(i, src_node, (src, port), dst_node, tuple(dsts), kind))
    for cl in links:
        wires[cl.src_node].append(WireSpec(cl.src[0], cl.src[1], cl.tx_block, "in",
                                           cross_line[(cl.src[0], cl.src[1], cl.dst_node)]))
        for dst, dport in cl.dsts:
            wires[cl.dst_node].append(WireSpec(cl.rx_block, "out", dst, dport, 0))
    extra_blocks: dict[str, list[BlockSpec]] = {master: [], slave: []}
    metrics: dict[str, dict[str, tuple[str, ...]]] = {master: {}, slave: {}}
    for cname, per_node in cost_in.items():
        cb = costs[cname]
        owner = master if cname in home[master] else slave
        local = per_node.get(owner, {})
        if all(local.get(p, True) for p in ("r", "y", "u")):
            metrics[owner][cname] = ERROR_METRICS + EFFORT_METRICS
            continue
        twin = slave if owner == master else master
        if cname in home[twin]:
            raise _err(spec, cb.line, "nodes", f"cost block '{cname}' is on both nodes")
        extra_blocks[twin].append(cb)
        srcs = {w.dst_port: w for w in spec.wires if w.dst == cname}
        for p in ("r", "y", "u"):
            w = srcs[p]
            if w.src in home[twin]:
                wires[twin].append(w)
                local_twin = True
            else:
                z = f"zero_{cname}_{p}"
                kind, width = _port_kind(full, spec, w.src, w.src_port)
                zeros[twin].append((z, "dense" if kind == "dense" else "value", width))
                wires[twin].append(WireSpec(z, "out", cname, p, w.line))
                local_twin = False
            per_node.setdefault(twin, {})[p] = local_twin
        for node in (owner, twin):
            has = per_node.get(node, {})
            got: tuple[str, ...] = ()
            if has.get("r") and has.get("y"):
                got += ERROR_METRICS
            if has.get("u"):
                got += EFFORT_METRICS
            metrics[node][cname] = got
        for group in (ERROR_METRICS, EFFORT_METRICS):
            if not any(set(group) <= set(metrics[n][cname]) for n in (owner, twin)):
                raise _err(spec, cb.line, f"blocks.{cname}", "the cost's inputs r and y must "
                           "be on one node (u may be on the other)")
    log_node: dict[str, list[str]] = {master: [], slave: []}
    log_spec: dict[str, list[tuple[str, str, str, int]]] = {master: [], slave: []}
    for entry in spec.log:
        node = master if entry[1] in home[master] else slave
        log_node[node].append(entry[0])
        log_spec[node].append(entry)
    plans = []
    for node in (master, slave):
        blocks = tuple(b for b in spec.blocks if b.name in home[node]) + \
            tuple(extra_blocks[node])
        nspec = replace(spec, name=f"{spec.name}.{node}", blocks=blocks,
                        wires=tuple(wires[node]), log=tuple(log_spec[node]), nodes=())
        cost_names = [b.name for b in blocks if b.type == "cost"]
        cm = metrics[node].get(cost_names[0], ERROR_METRICS + EFFORT_METRICS) \
            if cost_names else ()
        plans.append(NodePlan(node, node == master, nspec,
                              tuple(cl for cl in links if cl.src_node == node),
                              tuple(cl for cl in links if cl.dst_node == node),
                              tuple(dict.fromkeys(zeros[node])), tuple(log_node[node]),
                              cost_names[0] if cost_names else None, cm))
    return SplitPlan(spec, plans[0], plans[1], tuple(links), full.base_step, full.horizon,
                     dict(full.params))


def _late_blocks(d: Diagram, rx_names: set[str]) -> frozenset[str]:
    producer = {sid: b.name for b in d.blocks for sid in b.out_ids}
    late = set(rx_names)
    for b in d.blocks:  # execution order: producers come first
        for port, sid in zip(b.inputs, b.in_ids, strict=True):
            if port.name in b.feedthrough and producer.get(sid) in late:
                late.add(b.name)
                break
    return frozenset(late)


def build_node(plan: SplitPlan, node: str, overrides: Mapping[str, Any] | None = None, *,
               network: bool = True, engine: str = "interpreted") -> NodeDiagram:
    """Build the diagram of ``node`` ("plant", "controller", "master" or "slave")."""
    np_ = plan.node(node)
    extra: dict[str, Block] = {}
    tx = {cl.link_id: UdpOut(cl.tx_block, cl.link_id, cl.kind) for cl in np_.tx}  # type: ignore[arg-type]
    rx = {cl.link_id: UdpIn(cl.rx_block, cl.link_id, cl.kind) for cl in np_.rx}  # type: ignore[arg-type]
    for blk in (*tx.values(), *rx.values()):
        extra[blk.name] = blk
    for name, kind, width in np_.zeros:
        extra[name] = Zeros(name, kind, width if kind == "dense" else 1)  # type: ignore[arg-type]
    node_overrides = _node_overrides(plan, np_, overrides)
    d = build(np_.spec, node_overrides, network=network, engine=engine,
              base_step=plan.base_step, horizon=plan.horizon, extra=extra)
    late = _late_blocks(d, {b.name for b in rx.values()}) if np_.master else frozenset()
    bad = sorted(b.name for b in tx.values() if b.name in late)
    if bad:
        raise _err(plan.spec, 0, "nodes", f"'{bad[0]}' depends within one tick on data from "
                   "the other node, which depends on data from this node: the lock-step "
                   "protocol cannot run such a loop (add a delay, e.g. a packetiser)")
    return NodeDiagram(np_, d, tx, rx, late)


def _node_overrides(plan: SplitPlan, node: NodePlan,
                    overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """The overrides that concern this node: diagram parameters, and block parameters of the
    node's own blocks (``--set sc.packet_drop.p=0.2`` goes to the node that holds ``sc``)."""
    names = {b.name for b in node.spec.blocks}
    out = {}
    for k, v in (overrides or {}).items():
        if "." not in k or k.split(".")[0] in names:
            out[k] = v
    return out


class PhasedRunner(Runner):
    """:class:`Runner` whose tick is split: ``early`` outputs, ``late`` outputs, ``close``."""

    def __init__(self, nd: NodeDiagram, seed: int) -> None:
        super().__init__(nd.diagram, [seed], keep=1)
        late = nd.late
        self.phases = [([b for b in lst if b.name not in late], [b for b in lst if b.name in late])
                       for lst in self.lists]
        self.late_names = late

    def _now(self) -> tuple[tuple[list[Any], list[Any]], list[Any]]:
        k = self.k
        if k >= self.start:
            j = (k - self.start) % self.hyper
            return self.phases[j], self.updaters[j]
        due = [b for b in self.blocks if b.sample.hit(k)]
        return ([b for b in due if b.name not in self.late_names],
                [b for b in due if b.name in self.late_names]), due

    def early(self) -> None:
        for b in self._now()[0][0]:
            b.output(self.k, self.sig)

    def late(self) -> None:
        for b in self._now()[0][1]:
            b.output(self.k, self.sig)

    def close(self) -> None:
        k, sig = self.k, self.sig
        if k < self.ticks:
            for arr, sid, kind, n in self.plan:
                v = sig[sid]
                arr[:, k] = v[:n] if kind == "value" else v.value[:n]
        for b in self._now()[1]:
            b.update(k, sig)
        self.k = k + 1

    def value(self, sid: int) -> float:
        v = self.sig[sid]
        return float(v[0] if not hasattr(v, "value") else v.value[0])


def warm_up(plan: SplitPlan, node: str, overrides: Mapping[str, Any] | None, ticks: int, *,
            network: bool = True, engine: str = "interpreted") -> None:
    """Step a throwaway copy of a node diagram for ``ticks`` ticks, so that the first real
    step does not pay for first calls (allocations, caches).  The copy has its own blocks
    and chart instances: the real run is untouched."""
    nd = build_node(plan, node, overrides, network=network, engine=engine)
    run = PhasedRunner(nd, 0)
    for _ in range(min(ticks, run.ticks)):
        run.early()
        run.late()
        for blk in nd.tx.values():
            blk.take()
        run.close()
