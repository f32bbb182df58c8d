"""What a test-bed node is told (:class:`NodeScenario`, :class:`NodeOptions`) and what it
reports (:class:`NodeReport`, written as ``<node>.status.json``); the loops that use them are
in :mod:`ncs_fsm.testbed.node`, and docs/testbed.md describes every field."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from ..simulate import SCENARIO_PARAMS, load
from .clock import DEFAULT_SPIN_S
from .transport import Address

LOOPBACK = "127.0.0.1"
DEFAULT_PORTS = {"plant": (47110, 47111), "controller": (47120, 47121)}


@dataclass(frozen=True)
class NodeScenario:
    """What both nodes must agree on; ``digest`` is checked at start."""

    diagram: str | None = None
    overrides: tuple[tuple[str, Any], ...] = ()
    network: bool = True
    seed: int = 0
    horizon: float | None = None
    engine: str = "interpreted"

    @classmethod
    def make(cls, diagram: str | None = None, *, kp: float | None = None,
             ki: float | None = None, p_drop: float | None = None,
             delay_max: float | None = None, delay_law: str | None = None,
             sets: Mapping[str, Any] | None = None, **kw: Any) -> NodeScenario:
        over: dict[str, Any] = dict(sets or {})
        given = {"kp": kp, "ki": ki, "p_drop": p_drop, "delay_max": delay_max,
                 "delay_law": delay_law}
        over.update({SCENARIO_PARAMS[k]: v for k, v in given.items() if v is not None})
        return cls(diagram, tuple(sorted(over.items())), **kw)

    def record(self) -> dict[str, Any]:
        """The scenario as the status file keeps it (``testbed replay`` rebuilds it)."""
        return {"diagram": os.path.abspath(load(self.diagram).file), "overrides": [list(o) for o in
                                                                  self.overrides],
                "network": self.network, "seed": self.seed, "horizon": self.horizon,
                "engine": self.engine, "digest": self.digest()}

    def digest(self) -> int:
        from ..chart.yamlio import MAX_FILE_BYTES
        from ..userfile import read_bytes

        spec = load(self.diagram)  # its bytes read again as the loader read them: bounded
        text = hashlib.sha256(read_bytes(spec.file, MAX_FILE_BYTES, "max_file_bytes")).hexdigest()
        blob = json.dumps([text, [[k, str(v)] for k, v in self.overrides], self.network,
                           self.seed, self.horizon, self.engine])
        return int.from_bytes(hashlib.sha256(blob.encode()).digest()[:7], "big")


@dataclass(frozen=True)
class NodeOptions:
    """Addresses, timing and files of one node (seconds; addresses are (host, port))."""

    data: Address
    sync: Address
    peer_data: Address
    peer_sync: Address
    out_dir: str
    key: bytes | None = None
    clock: str = "wall"  # or "simulated"
    peer_timeout_s: float = 1.0
    start_timeout_s: float = 20.0
    reply_timeout_s: float | None = None  # master; default half a base step
    data_wait_s: float | None = None  # slave; default half a base step
    spin_s: float = DEFAULT_SPIN_S
    safe_u: float | None = None
    flush_every: int = 1
    ready_file: str | None = None
    warmup_ticks: int = 20
    fifo: int | None = None  # SCHED_FIFO priority for the run (needs root / CAP_SYS_NICE)
    cpu: int | None = None  # pin the node to this CPU


def default_options(node: str, out_dir: str, host: str = LOOPBACK,
                    peer_host: str = LOOPBACK, **kw: Any) -> NodeOptions:
    other = "controller" if node == "plant" else "plant"
    (d, s), (pd, ps) = DEFAULT_PORTS[node], DEFAULT_PORTS[other]
    return NodeOptions((host, d), (host, s), (peer_host, pd), (peer_host, ps), out_dir, **kw)


@dataclass(frozen=True)
class NodeReport:
    """What a node did; written as ``<node>.status.json``."""

    node: str
    role: str
    status: str  # ok, peer_lost, interrupted, refused, start_timeout, error
    exit_code: int
    message: str
    steps: int
    ticks: int
    timing: dict[str, float]
    counters: dict[str, int]
    rejected: dict[str, int]
    links: dict[str, dict[str, int]]
    cost: dict[str, float]
    cost_metrics: tuple[str, ...]
    safe_output: dict[str, float]
    files: dict[str, str]
    sched: str = "default scheduling"
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)  # non-array fields
    auth: str = "none"  # "hmac-sha256": every datagram needs a valid tag; "none": keyless
    scenario: dict[str, Any] = field(default_factory=dict)  # NodeScenario.record(), for replay

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
