"""``testbed plant|controller|run|linktest|stallcheck``."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .common import (
    EXIT_FAIL,
    EXIT_OK,
    UsageError,
    _cpu,
    _nonneg,
    _number,
    _Parser,
    _positive,
    _positive_int,
    _scenario_kwargs,
    add_scenario_options,
    json_clean,
)


def _hostport(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def _testbed_common(args: argparse.Namespace) -> tuple[Any, bytes | None]:
    from ..testbed.node import NodeScenario
    from ..testbed.run import read_key

    kw = _scenario_kwargs(args)
    scenario = NodeScenario.make(args.diagram, kp=kw["kp"], ki=kw["ki"], p_drop=kw["p_drop"],
                                 delay_max=kw["delay_max"], delay_law=kw["delay_law"],
                                 sets=kw["sets"], network=not args.no_network, seed=kw["seed"],
                                 horizon=kw["horizon"])
    try:
        key = read_key(args.key_file)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--key-file: {exc}") from None
    return scenario, key


def cmd_testbed_node(args: argparse.Namespace) -> int:
    from ..testbed.clock import DEFAULT_SPIN_S
    from ..testbed.node import default_options, run_node
    from ..testbed.run import load_config

    conf: dict[str, Any] = {}
    if args.config:
        try:
            conf = load_config(args.config)
        except (OSError, ValueError) as exc:
            raise UsageError(f"--config: {exc}") from None
    for name in ("key_file", "clock", "peer_timeout", "start_timeout", "reply_timeout",
                 "data_wait", "safe_u", "flush_every", "out", "fifo", "cpu", "spin"):
        if getattr(args, name) is None and name in conf:
            setattr(args, name, conf[name])
    scenario, key = _testbed_common(args)
    opts = default_options(args.node, args.out or ".", key=key, clock=args.clock or "wall",
                           peer_timeout_s=float(args.peer_timeout or 1.0),
                           start_timeout_s=float(args.start_timeout or 20.0),
                           reply_timeout_s=args.reply_timeout, data_wait_s=args.data_wait,
                           safe_u=args.safe_u, flush_every=int(args.flush_every or 1),
                           ready_file=args.ready_file, fifo=args.fifo, cpu=args.cpu,
                           spin_s=DEFAULT_SPIN_S if args.spin is None else float(args.spin))
    from dataclasses import replace

    addrs: dict[str, Any] = {}
    for name in ("data", "sync", "peer_data", "peer_sync"):
        val = getattr(args, name) or conf.get(name)
        try:
            if val is not None:
                addrs[name] = val if isinstance(val, tuple) else _hostport(str(val))
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--config {name}: {exc}") from None
    opts = replace(opts, **addrs)
    try:
        rep = run_node(args.node, scenario, opts)
    except OSError as exc:
        print(f"error: {args.node} node: cannot open its sockets: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.json:
        print(json.dumps(json_clean(rep.as_dict()), allow_nan=False))
    else:
        tm = rep.timing
        print(rep.message, file=sys.stdout if rep.exit_code == 0 else sys.stderr)
        print(f"{rep.steps} steps; lateness median/p99/max {tm['lateness_median_ms']:.3f}/"
              f"{tm['lateness_p99_ms']:.3f}/{tm['lateness_max_ms']:.3f} ms, TET "
              f"{tm['tet_median_ms']:.3f}/{tm['tet_p99_ms']:.3f}/{tm['tet_max_ms']:.3f} ms, "
              f"{rep.counters['overruns']} overruns, {rep.rejected['total']} datagrams rejected")
    return rep.exit_code


def cmd_testbed_run(args: argparse.Namespace) -> int:
    from ..simulate import PAPER_J
    from ..testbed.netns import NetnsError, NetnsUnavailable
    from ..testbed.run import TestbedConfig, run_testbed, write_results

    scenario, key = _testbed_common(args)
    cfg = TestbedConfig(scenario, args.out, clock=args.clock, key=key, netns=args.netns,
                        peer_timeout_s=args.peer_timeout, reply_timeout_s=args.reply_timeout,
                        fifo=args.fifo, pin=args.pin, spin_s=args.spin)
    try:
        res = run_testbed(cfg)
    except NetnsUnavailable as exc:
        print(f"error: --netns is not possible here: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except NetnsError as exc:
        print(f"error: --netns: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.out and res.J.size:
        write_results(res, args.out, PAPER_J, title=f"real-time test-bed, "
                      f"Kp={res.scenario.get('kp')}, Ki={res.scenario.get('ki')}")
    d = res.as_dict()
    if args.json:
        print(json.dumps(json_clean(d), allow_nan=False))
    else:
        for m in res.messages:
            print(m, file=sys.stderr)
        if res.J.size:
            print(f"J = {d['J_mean']:.6f} (ITAE {d['ITAE']:.6f}, ISCO {d['ISCO']:.6f}); "
                  f"{res.t.size} steps of {res.scenario['base_step']:g} s")
        print(f"master lateness median/p99/max {d['lateness_median_ms']:.3f}/"
              f"{d['lateness_p99_ms']:.3f}/{d['lateness_max_ms']:.3f} ms, TET "
              f"{d['tet_median_ms']:.3f}/{d['tet_p99_ms']:.3f}/{d['tet_max_ms']:.3f} ms, "
              f"{d['overruns']} overruns, {d['late_replies']} late replies")
        for name, st in d["links"].items():
            print(f"link {name}: {st['sent']:.0f} sent, {st['dropped']:.0f} dropped, "
                  f"{st['discarded']:.0f} discarded, {st['received']:.0f} received")
        for name, u in d["udp"].items():
            print(f"udp {name} ({u['from']} -> {u['to']}): {u['sent']} sent, {u['received']} "
                  f"received, {u['late']} late, {u['lost']} lost")
        if args.out:
            print(f"logs and figures written to {args.out}")
    return res.exit_code


def cmd_testbed_linktest(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from ..testbed.linktest import run_linktest
    from ..testbed.netns import NetnsError, NetnsPair, NetnsUnavailable, run_linktest_in_netns
    from ..testbed.run import read_key

    try:
        key = read_key(args.key_file)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--key-file: {exc}") from None
    try:
        if args.netns:
            with NetnsPair() as pair:
                res = run_linktest_in_netns(pair, args.rate, args.duration, key=key)
        else:
            res = run_linktest(args.rate, args.duration, mode=args.mode, key=key)
    except NetnsUnavailable as exc:
        print(f"error: --netns is not possible here: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except (NetnsError, RuntimeError) as exc:
        print(f"error: link test failed: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if args.json:
        print(json.dumps(json_clean(asdict(res)), allow_nan=False))
    else:
        print(f"{res.sent} sent at {res.rate_hz:g} Hz for {res.duration_s:g} s: {res.lost} lost "
              f"({res.loss_ratio:.2%}), {res.duplicates} duplicated, {res.reordered} reordered; "
              f"one-way latency median/p99/max {res.latency_median_ms:.3f}/"
              f"{res.latency_p99_ms:.3f}/{res.latency_max_ms:.3f} ms, jitter "
              f"{res.jitter_ms:.3f} ms")
    return EXIT_OK


def cmd_testbed_stallcheck(args: argparse.Namespace) -> int:
    from ..testbed.stallcheck import available_cpus, run_stallcheck

    period_ms = 1e3 / args.rate
    try:  # --duration is positive and every --cpu available (argparse): what is left is --cpu
        reports = run_stallcheck(args.cpu or available_cpus(), args.duration,
                                 together=not args.alone)
    except ValueError as exc:
        raise UsageError(f"--cpu: {exc}") from None
    if args.json:
        print(json.dumps(json_clean({"period_ms": period_ms,
                                     "checks": [r.summary(period_ms) for r in reports]}),
                         allow_nan=False))
        return EXIT_OK
    print(f"spin loop pinned to each CPU for {args.duration:g} s; a gap is time it did not run "
          f"(step period at {args.rate:g} Hz: {period_ms:g} ms)")
    for r in reports:
        print(f"cpu {r.cpu} {'with the others' if r.together else 'alone'}: "
              f"{r.count_over(1.0)} gaps over 1 ms, {r.count_over(period_ms)} over the period, "
              f"longest {r.longest_ms:.2f} ms")
        if not r.together or r is reports[-1]:  # one steal figure per check (machine-wide)
            steal = f"{r.steal_ms:.0f} ms" if r.steal_ms is not None else "n/a"
            print(f"  hypervisor steal, all CPUs, during that check: {steal}")
    worst = max(reports, key=lambda r: r.longest_ms)
    if worst.longest_ms > period_ms:
        print(f"a busy loop was held off cpu {worst.cpu} for {worst.longest_ms:.1f} ms, longer "
              f"than a {args.rate:g} Hz step: a step in progress then would overrun")
    return EXIT_OK


SPIN_HELP = ("busy-wait this last part of every wait for the deadline instead of sleeping "
             "(default 0.0005; 0: sleep only)")


def add_commands(sub: Any) -> None:
    tb = sub.add_parser("testbed", help="real-time test-bed: plant and controller nodes over UDP")
    tsub = tb.add_subparsers(dest="testbed_command", required=True, parser_class=_Parser)
    for node, text in (("plant", "the plant node (master: own clock, sends the pulse)"),
                       ("controller", "the controller node (slave: stepped by the pulse)")):
        p = tsub.add_parser(node, help=text)
        add_scenario_options(p)
        p.set_defaults(func=cmd_testbed_node, node=node)
        p.add_argument("--config", metavar="FILE", help="JSON/YAML file with these options")
        for opt in ("data", "sync", "peer-data", "peer-sync"):
            p.add_argument(f"--{opt}", type=_hostport, metavar="HOST:PORT",
                           help=f"{opt.replace('-', ' ')} socket (default 127.0.0.1, fixed port)")
        p.add_argument("--clock", choices=("wall", "simulated"), default=None)
        p.add_argument("--peer-timeout", type=_positive, help="peer silent this long: stop (1 s)")
        p.add_argument("--start-timeout", type=_positive, help="wait for the peer at start (20 s)")
        p.add_argument("--reply-timeout", type=_positive, help="plant: wait for the reply "
                       "this long after the deadline (half a step)")
        p.add_argument("--data-wait", type=_positive, help="controller: wait for the data of "
                       "a pulse at most this long (half a step)")
        p.add_argument("--safe-u", type=_number, help="plant: input held when the controller "
                       "is lost (default: its last value)")
        p.add_argument("--flush-every", type=_positive_int, help="flush the log every N steps")
        p.add_argument("--ready-file", help=argparse.SUPPRESS)
        p.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                       help="run with SCHED_FIFO priority PRIO (needs root)")
        p.add_argument("--cpu", type=_cpu, metavar="N", help="pin the node to CPU N")
        p.add_argument("--spin", type=_nonneg, metavar="SECONDS", help=SPIN_HELP)
        p.add_argument("--no-network", action="store_true", help="links replaced by wires")
        p.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    r = tsub.add_parser("run", help="run both nodes here, merge the logs, compute J")
    add_scenario_options(r)
    r.add_argument("--no-network", action="store_true", help="links replaced by wires")
    r.add_argument("--netns", action="store_true", help="the nodes in two network namespaces "
                   "joined by a veth pair (needs root)")
    r.add_argument("--clock", choices=("wall", "simulated"), default="wall",
                   help="simulated: no pacing, as fast as the lock-step goes")
    r.add_argument("--peer-timeout", type=_positive, default=1.0)
    r.add_argument("--reply-timeout", type=_positive, default=None)
    r.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    r.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                   help="both nodes with SCHED_FIFO priority PRIO (needs root)")
    r.add_argument("--spin", type=_nonneg, metavar="SECONDS", help=SPIN_HELP)
    r.add_argument("--pin", action=argparse.BooleanOptionalAction, default=True,
                   help="pin the plant node to the last CPU and the controller node to the "
                   "first, where there are two or more (default: on)")
    r.set_defaults(func=cmd_testbed_run)
    lt = tsub.add_parser("linktest", help="continuous packets: loss, one-way latency, jitter")
    lt.add_argument("--rate", type=_positive, default=100.0, help="packets per second")
    lt.add_argument("--duration", type=_positive, default=5.0, help="seconds")
    lt.add_argument("--mode", choices=("thread", "process"), default="process")
    lt.add_argument("--netns", action="store_true", help="across a veth between namespaces")
    lt.add_argument("--key-file", help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    lt.add_argument("--json", action="store_true")
    lt.set_defaults(func=cmd_testbed_linktest)
    sc = tsub.add_parser("stallcheck", help="how long the machine holds a busy CPU off: "
                         "the floor under any real-time step")
    sc.add_argument("--duration", type=_positive, default=10.0, help="seconds per check")
    sc.add_argument("--rate", type=_positive, default=100.0,
                    help="step rate whose period the gaps are compared with (Hz)")
    sc.add_argument("--cpu", type=_cpu, action="append", metavar="N",
                    help="check CPU N (repeatable; default: every CPU available)")
    sc.add_argument("--alone", action="store_true",
                    help="only one CPU at a time (skip the check of all CPUs at once)")
    sc.add_argument("--json", action="store_true")
    sc.set_defaults(func=cmd_testbed_stallcheck)
