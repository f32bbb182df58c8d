"""The compiled engine's messages, array locals, ``sum()``, ``//`` and ``%`` of double arrays and
``normal()`` against the batch engine, bit for bit (lane i of a compiled run equals the batch
engine's lane i: J, every logged signal, the packet tables and counts, the overflow counts).

What each test compiles (numba; the machine code is cached on disk, so later runs load it):

- the helpers ``r_normal``, ``np_floordiv``, ``np_remainder``, ``pairwise_sum`` (a few
  seconds, once);
- ``test_expression_gaps_equal_batch``: a one-chart diagram (a step and a chart of a function
  with an array local, a double ``sum``, array ``//`` and ``%`` and ``normal``);
- ``test_arq_loop_with_message_and_netem_links_equals_batch``: the ARQ loop
  (charts/examples/arq_loop.yaml, the paper loop with ARQ links) with the message delay chart
  (charts/examples/random_delay_messages.yaml) in place of random_delay.yaml in both links, the
  ARQ link kept in sc, packet drop and netem (charts/links/netem_delay.yaml, paretonormal jitter:
  ``normal()`` and ``**``; its frame feeds the message chart's input message) in ca, with the
  chart ticks in modules of their own: the largest compile of this file (about 45 s of CPU
  from an empty cache; the whole file about 75 s), one diagram covering the charts the
  compiled engine used to refuse or had checked only by hand (a diagram of each would cost
  their sum); ``test_netem_link_from_the_command_line`` runs the same diagram through
  ``ncs-fsm simulate --link`` (the same code: loaded, not compiled again);
- ``test_message_conformance_chart_compiled_equals_ir_scalar_and_batch``: six small charts on
  the compiled chart harness (about 3 s each).

The transcendental functions of ``normal()`` (``log1p``, ``cos``; ``sqrt`` is exact) are the C
library's in numba and in numpy on this platform; the test below checks equality on 3000
draws, as tests/test_engine_jit.py does for the exponential law's ``log`` and ``exp``
(docs/engine-semantics.md, "Engines", states the bound where the libraries differ).
"""

from __future__ import annotations

import json
import math
import os
import random
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

import test_statechart_messages_conformance as conformance  # noqa: E402
from jit_chart_helpers import check_compiled, seeded_steps  # noqa: E402
from statechart_helpers import Step  # noqa: E402
from statechart_helpers import load as chart_load  # noqa: E402
from test_engine_jit import _same_run  # noqa: E402

from ncs_fsm.cli import main  # noqa: E402
from ncs_fsm.diagram.build import build  # noqa: E402
from ncs_fsm.diagram.links import replace_links  # noqa: E402
from ncs_fsm.diagram.schedule import run  # noqa: E402
from ncs_fsm.engine.jit import runtime as rt  # noqa: E402
from ncs_fsm.engine.random import derive_seeds, stream_key, u01  # noqa: E402
from ncs_fsm.simulate import load  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------- helpers of the code
def test_normal_draws_the_interpreted_engines_bits() -> None:
    """normal(mu, sd) of interp_draws.py: u1, u2 (sub-draws 0 and 1 of one occurrence), then
    mu + sd * (sqrt(-2 log1p(-u1)) * cos(2 pi u2)), numpy's functions on scalars."""
    rng = random.Random(7)
    for i in range(3000):
        key = stream_key(rng.randrange(1 << 31), f"n{i % 5}")
        k, site = rng.randrange(1 << 30), rng.randrange(64)
        mu, sd = rng.uniform(-3, 3), rng.uniform(0, 4)
        ints = np.zeros(1 + 2 * 64, dtype=np.int64)
        ints[1::2] = -1
        ints[0] = k
        got = [rt.r_normal(ints, 1, np.uint64(key), site, mu, sd) for _ in range(2)]
        want = []
        for occ in range(2):
            u1, u2 = u01(key, k, site, occ, 0), u01(key, k, site, occ, 1)
            r = np.sqrt(-2.0 * np.log1p(np.float64(-u1)))
            want.append(mu + sd * (r * np.cos(np.float64(2.0 * math.pi * u2))))
        assert got == want
    with pytest.raises(rt.LaneFault):
        rt.r_normal(ints, 1, np.uint64(1), 0, 0.0, -1.0)


def _bits(x: np.ndarray) -> np.ndarray:
    return np.where(np.isnan(x), np.nan, x).view(np.int64)


def test_floor_divide_and_remainder_of_doubles_are_numpys() -> None:
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, 1.0, -1.0, 3.0, -3.0, 0.5, 1e308,
               -1e308, 5e-324, 7.0, 2.0 ** 53, 0.1]
    rng = np.random.default_rng(2)
    a = np.concatenate([rng.normal(size=4000) * 10.0 ** rng.integers(-3, 4, 4000),
                        np.repeat(special, len(special))])
    b = np.concatenate([rng.normal(size=4000) * 10.0 ** rng.integers(-3, 4, 4000),
                        np.tile(special, len(special))])
    with np.errstate(all="ignore"):
        fd, rm = np.floor_divide(a, b), np.remainder(a, b)
    got_d = np.array([rt.np_floordiv(x, y) for x, y in zip(a, b, strict=True)])
    got_r = np.array([rt.np_remainder(x, y) for x, y in zip(a, b, strict=True)])
    assert np.array_equal(_bits(got_d), _bits(fd))
    assert np.array_equal(_bits(got_r), _bits(rm))


def test_pairwise_sum_is_numpys_row_sum() -> None:
    """numpy's add.reduce of a double row (pairwise: 8 partial sums, blocks of 128 halved), of
    a 1-D array (IR-scalar path) and of a (lanes, n) array's rows (the batch engine)."""
    rng = np.random.default_rng(1)
    for n in [*range(0, 140), 255, 256, 257, 1000, 1031, 9000]:
        a = rng.normal(size=(3, n)) * 10.0 ** rng.integers(-6, 6, (3, n))
        rows = np.ascontiguousarray(a).sum(axis=1)
        for i in range(3):
            assert rt.pairwise_sum(a[i]) == a[i].sum() == rows[i], n
    assert str(rt.pairwise_sum(np.array([-0.0]))) == str(np.array([-0.0]).sum())


# --------------------------------------------------------------- a chart of expressions
EXPRS = """\
chart: exprs
sample_time: 0.1
data:
  u:    {scope: input, type: double}
  v:    {scope: local, type: double, size: n, initial: 0.5}
  n:    {scope: parameter, type: int, initial: 12}
  s:    {scope: output, type: double, initial: 0.0}
  z:    {scope: output, type: double, initial: 0.0}
  c:    {scope: output, type: int, initial: 0}
  m:    {scope: output, type: double, initial: 0.0}
  k:    {scope: output, type: int, initial: 0}
  Q:    {scope: local, type: double, message: {queue: priority, capacity: 3,
                                               priority: {type: double, order: descending}}}
  L:    {scope: local, type: int, message: {queue: lifo, capacity: 2}}
functions:
  step_all:
    body: |
      w = v * 3.5 - u
      w = w // 0.75 + w % -1.25
      v = w / 7.0 + normal(0.0, 1.0)
      s = sum(v) + sum(w * 0.5)
      c = count(w > 0.0)
      z = normal(u, 2.0) + sum(v // 0.5)
  queues:
    body: |
      Q.data = s
      Q.priority = z
      send(Q)
      L.data = c
      send(L)
      k = dropped(L) + dropped(Q) + (length(Q) if receive(Q) else -1)
      if isvalid(Q):
          m = s + Q.data
          if Q.data > 0.0:
              discard(Q)
default: {to: A}
states:
  A:
    during: |
      step_all()
      queues()
    transitions:
      - {to: B, event: L, condition: L.data > 6}
  B:
    entry: k = k + 100 * L.data
    transitions:
      - {to: A}
"""
EXPRS_DIAGRAM = """\
diagram: d
horizon: 4.0
blocks:
  ref: {type: step, time: 0.5, initial: 0.25, final: 1.5}
  g:   {type: chart, file: exprs.yaml}
wires:
  - ref.out -> g.u
log:
  s: g.s
  z: g.z
  c: g.c
  m: g.m
  k: g.k
"""


def test_expression_gaps_equal_batch(tmp_path: Path) -> None:
    """An array local (``w``, assigned twice), sum() of double arrays, ``//`` and ``%`` of a
    double array by a double, normal() at two call sites; a descending double priority queue
    and a LIFO queue of capacity 2 (drops), receive() and a read of M.data inside expressions
    (helper calls), a message-triggered transition: the same bits as the batch engine."""
    (tmp_path / "exprs.yaml").write_text(EXPRS)
    (tmp_path / "d.yaml").write_text(EXPRS_DIAGRAM)
    spec = load(str(tmp_path / "d.yaml"))
    seeds = derive_seeds(4, 3)
    full = ("s", "z", "c", "m", "k")
    c = run(build(spec, engine="compiled"), seeds, keep=3, full=full)
    b = run(build(spec, engine="batch"), seeds, keep=3, full=full)
    for k in full:
        assert np.array_equal(c.logs[k], b.logs[k]), k
    assert np.all(np.isfinite(c.logs["s"])) and c.logs["c"].max() > 0
    assert len(set(c.logs["z"][:, -1].tolist())) == 3  # the lanes draw differently
    assert c.logs["k"].max() >= 100 and np.ptp(c.logs["m"]) > 0  # B entered, Q.data read


# ------------------------------------------------------------------ the links with messages
MSG = {"chart": "examples/random_delay_messages.yaml", "name": "random_delay"}
NETEM = {"chart": "links/netem_delay.yaml", "name": "netem"}
LINKS = {"sc": ["examples/arq_link.yaml", MSG, "ooo_removal.yaml"],
         "ca": ["packet_drop.yaml", NETEM, MSG, "ooo_removal.yaml"]}
SETS = {"ca.netem.jitter": 0.03, "ca.netem.delay": 0.05, "ca.netem.correlation": 0.3,
        "ca.netem.distribution": "paretonormal", "ca.netem.reorder": 0.2,
        "ca.random_delay.delay_max": 0.1}


@pytest.fixture(scope="module")
def arq_msg() -> Iterator[dict[str, object]]:
    """The diagram, with chart ticks in modules of their own (``NCS_FSM_JIT_CHARTS=module``,
    the default, set here whatever the environment says): each chart compiles once (the
    message chart is in both links), in half the CPU time of ``NCS_FSM_JIT_CHARTS=inline``
    (which the chart harness of tests/test_engine_jit_charts.py covers)."""
    spec = replace_links(load(str(ROOT / "charts" / "examples" / "arq_loop.yaml")), LINKS)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("NCS_FSM_JIT_CHARTS", "module")
        yield {"spec": spec, "compiled": build(spec, SETS, engine="compiled", horizon=12.0),
               "batch": build(spec, SETS, engine="batch", horizon=12.0)}


def test_arq_loop_with_message_and_netem_links_equals_batch(arq_msg: dict) -> None:
    seeds = derive_seeds(9, 4)
    full = ("y", "u_rx")
    c = run(arq_msg["compiled"], seeds, keep=2, full=full)
    b = run(arq_msg["batch"], seeds, keep=2, full=full)
    _same_run(c, b)
    assert c.logs["y"].std() > 0
    assert set(c.overflow) >= {"sc.random_delay", "ca.random_delay", "ca.netem"}


def test_message_queue_and_frame_overflow_equal_batch(arq_msg: dict) -> None:
    """Small queues and frames (parameters: the same compiled code): the overflow counts."""
    sets = {**SETS, "sc.random_delay.queue_size": 1, "sc.random_delay.out_width": 1,
            "ca.random_delay.queue_size": 1, "ca.random_delay.delay_max": 0.5,
            "ca.netem.out_width": 1, "p_drop": 0.3}
    spec = arq_msg["spec"]
    seeds = derive_seeds(10, 3)
    c = run(build(spec, sets, engine="compiled", horizon=12.0), seeds, keep=1)
    b = run(build(spec, sets, engine="batch", horizon=12.0), seeds, keep=1)
    _same_run(c, b)
    assert c.overflow["sc.random_delay"].min() > 0 and c.overflow["ca.random_delay"].max() > 0


def test_netem_link_from_the_command_line(arq_msg: dict,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """``ncs-fsm simulate --link`` with ``--engine compiled`` runs the diagram above (the same
    generated code: loaded, not compiled again) and reports what the batch engine reports."""
    stages = {"sc": "examples/arq_link.yaml,examples/random_delay_messages.yaml,ooo_removal.yaml",
              "ca": "packet_drop.yaml,links/netem_delay.yaml,"
                    "examples/random_delay_messages.yaml,ooo_removal.yaml"}
    names = {"netem": "netem_delay", "random_delay": "random_delay_messages"}
    sets = [f"{k.split('.')[0]}.{names[k.split('.')[1]]}.{k.split('.', 2)[2]}={v}"
            for k, v in SETS.items()]

    def cli(engine: str) -> dict:
        args = ["simulate", str(ROOT / "charts" / "examples" / "arq_loop.yaml"), "--runs", "2",
                "--seed", "3", "--horizon", "12", "--engine", engine, "--json"]
        args += [x for k, v in stages.items() for x in ("--link", f"{k}={v}")]
        args += [x for s in sets for x in ("--set", s)]
        assert main(args) == 0
        return json.loads(capsys.readouterr().out)
    got, want = cli("compiled"), cli("batch")
    assert got.pop("engine") == "compiled" and want.pop("engine") == "batch"
    got.pop("seconds"), want.pop("seconds")
    assert got == want  # J, the other integrals, the links' counts
    assert got["links"]["ca"]["sent"] > 0


# --------------------------------------------------- the message conformance charts, alone
MSG_CHARTS = ("V36", "V39_RELAY", "TIES", "FORWARD", "V41", "WITH_EVENTS")


@pytest.mark.parametrize("name", [k for k, v in vars(conformance).items() if isinstance(v, str)
                                  and v.lstrip().startswith("chart:")]
                         if os.environ.get("NCS_FSM_JIT_CONFORMANCE") == "all" else MSG_CHARTS)
def test_message_conformance_chart_compiled_equals_ir_scalar_and_batch(name: str) -> None:
    """tests/test_statechart_messages_conformance.py's charts (every queue kind, capacity and
    drops, triggers, forward, an output message, messages with events) on the compiled chart
    harness with random input messages: every storage key (the queues' contents and lengths
    included) after every tick is the IR-scalar path's, the outputs the batch engine's. Each
    compiles one small chart; ``NCS_FSM_JIT_CONFORMANCE=all`` runs all nine."""
    model = chart_load(getattr(conformance, name))
    check_compiled(model, seeded_steps(model, 11, messages=True), [1, 2, 3])


def test_nan_priority_into_a_full_queue_compiled_is_the_batch_error() -> None:
    """A send of a nan priority is refused before the queue's capacity is looked at
    (tests/test_statechart_messages_conformance.py, ``NAN_PRIORITY``: capacity 1): compiled
    code faults in the lanes that send it, full (lane 1) or not (lane 2), at the IR-scalar
    path's tick, and the batch engine's re-run names the first such lane. Before the batch
    engine refused it in full queues too, it named lane 2 here, and with only the full lane
    it ran through (the harness's ``RuntimeError``). Compiles one small chart (about 4 s)."""
    nan = float("nan")
    ok = [Step(), Step({"p": 1.0}), Step({"p": 2.0}), Step({"p": 1.0})]
    full = [Step(), Step({"p": 1.0}), Step({"p": nan}), Step({"p": 1.0})]
    empty = [Step(), Step(), Step({"p": nan}), Step({"p": 1.0})]
    model = chart_load(conformance.NAN_PRIORITY)
    for lanes, lane in (([ok, full, empty], 1), ([ok, full], 1), ([empty, ok], 0)):
        run = check_compiled(model, lanes, list(range(1, len(lanes) + 1)))
        assert run.faults.tolist() == [2 if s[2].inputs["p"] != s[2].inputs["p"] else -1
                                       for s in lanes]
        assert run.error is not None
        assert f"send(Q): the priority is nan in lane {lane} " in run.error
        assert "tick 2" in run.error
