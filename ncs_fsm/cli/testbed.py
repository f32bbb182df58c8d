"""``testbed plant|controller|run|replay|linktest|stallcheck``."""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Any

from ..errors import LoadError
from .common import (
    EXIT_FAIL,
    EXIT_OK,
    UsageError,
    _cpu,
    _number,
    _Parser,
    _path,
    _positive_int,
    _rate,
    _scenario_kwargs,
    _seconds,
    _seconds0,
    add_scenario_options,
    examples,
    json_clean,
)


def _fd(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected a file descriptor number, got {text!r}")
    return int(text)


_HOST = re.compile(r"[A-Za-z0-9][A-Za-z0-9.-]{0,252}")  # an IPv4 address or a host name


def _hostport(text: str) -> tuple[str, int]:
    """``HOST:PORT``: an IPv4 address or a host name (the test-bed's sockets are IPv4), and a
    port from 0 to 65535."""
    host, sep, port = text.rpartition(":")
    if not sep or not _HOST.fullmatch(host) or not (port.isascii() and port.isdigit()) \
            or len(port) > 5 or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT (an IPv4 address or a host name, "
                                         f"a port from 0 to 65535), got {text!r}")
    return host, int(port)


def _testbed_common(args: argparse.Namespace, default_out: str | None
                    ) -> tuple[Any, bytes | None, Any]:
    """The scenario (its diagram loaded and split: errors before any work), the key given
    (``--key-fd``, ``--key-file`` or ``$NCS_FSM_KEY``) and the output directory checked."""
    from ..testbed.node import NodeScenario
    from ..testbed.run import check_scenario, read_key
    from ..testbed.supervise import read_key_fd

    kw = _scenario_kwargs(args)
    scenario = NodeScenario.make(args.diagram, kp=kw["kp"], ki=kw["ki"], p_drop=kw["p_drop"],
                                 delay_max=kw["delay_max"], delay_law=kw["delay_law"],
                                 sets=kw["sets"], network=not args.no_network, seed=kw["seed"],
                                 horizon=kw["horizon"])
    plan = check_scenario(scenario)
    key_fd = getattr(args, "key_fd", None)
    if key_fd is not None:
        if args.key_file:
            raise UsageError("--key-fd: give either --key-fd or --key-file, not both")
        try:
            key: bytes | None = read_key_fd(key_fd)
        except (OSError, ValueError) as exc:
            raise UsageError(f"--key-fd {key_fd}: {exc}") from None
    else:
        try:
            key = read_key(args.key_file)
        except (OSError, ValueError) as exc:
            raise UsageError(f"--key-file: {exc}") from None
    _check_out(args.out or default_out)
    return scenario, key, plan


def _check_out(path: str | None) -> None:
    """``--out`` must be a directory we can write in, checked before the nodes start (the
    shared check of :mod:`ncs_fsm.cli.outputs`)."""
    if path is not None:
        from .outputs import check_out_dir

        check_out_dir(path, "--out")


def _rejected_line(d: dict[str, Any]) -> str:
    """``datagrams rejected: plant 0, controller 1 (1 seq_ahead)`` from ``as_dict()``."""
    parts = []
    for node, total in d["rejected"].items():
        why = d.get("rejected_reasons", {}).get(node, {})
        more = f" ({', '.join(f'{n} {r}' for r, n in why.items())})" if why else ""
        parts.append(f"{node} {total}{more}")
    return "datagrams rejected: " + ", ".join(parts)


def _auth_line(d: dict[str, Any]) -> str:
    if d.get("auth") == "hmac-sha256":
        src = "a key made for this run" if d.get("key") == "per-run" else "the given key"
        return f"authentication: HMAC-SHA256 tag on every datagram, {src}"
    return "authentication: none (--no-auth): forged datagrams are only bounded, not detected"


# The options a node's --config file may give, as keys (``peer_timeout`` or ``peer-timeout``).
CONFIG_KEYS = ("key_file", "clock", "peer_timeout", "start_timeout", "reply_timeout", "data_wait",
               "safe_u", "flush_every", "out", "fifo", "cpu", "spin", "data", "sync",
               "peer_data", "peer_sync")


def config_types(p: argparse.ArgumentParser) -> dict[str, tuple[Any, Any]]:
    """The type and choices of each option of :data:`CONFIG_KEYS`, from the parser itself: a
    config file's values are checked as the same options on the command line are."""
    return {a.dest: (a.type, a.choices) for a in p._actions if a.dest in CONFIG_KEYS}


def load_config(path: str, types: dict[str, tuple[Any, Any]]) -> dict[str, Any]:
    """A node config file (a JSON or YAML mapping ``option: value``), read bounded like every
    file a user names; each value checked by its option's type. LoadError: file:line: key."""
    from ..chart.yamlio import read_yaml_file
    from ..errors import Diagnostic, did_you_mean

    root = read_yaml_file(path)
    if not isinstance(root.value, dict):
        raise LoadError([Diagnostic(path, root.line, "", "expected a mapping of option: value "
                                    "(a node config file)")])
    out: dict[str, Any] = {}
    for key, node in root.value.items():
        name = key.replace("-", "_")

        def bad(message: str, key: str = key, line: int = node.line) -> LoadError:
            return LoadError([Diagnostic(path, line, key, message)])
        if name not in types:
            raise bad("not an option of a node config file" + did_you_mean(name, CONFIG_KEYS))
        v = node.value
        if isinstance(v, bool) or not isinstance(v, str | int | float):
            raise bad("expected one value, as the option takes it on the command line")
        kind, choices = types[name]
        text = repr(v) if isinstance(v, float) else str(v)
        try:
            value = kind(text) if kind is not None else text
        except argparse.ArgumentTypeError as exc:
            raise bad(str(exc)) from None
        if choices is not None and value not in choices:
            raise bad(f"expected one of {', '.join(choices)}, got {text!r}")
        if name in out:
            raise bad(f"given twice (as {name} and {name.replace('_', '-')})")
        out[name] = value
    return out


def cmd_testbed_node(args: argparse.Namespace) -> int:
    from ..testbed.clock import DEFAULT_SPIN_S
    from ..testbed.node import default_options, run_node

    conf = load_config(args.config, args.config_types) if args.config else {}
    for name in CONFIG_KEYS:  # the command line wins
        if getattr(args, name) is None and name in conf:
            setattr(args, name, conf[name])
    scenario, key, _ = _testbed_common(args, ".")
    opts = default_options(args.node, args.out or ".", key=key, clock=args.clock or "wall",
                           peer_timeout_s=float(args.peer_timeout or 1.0),
                           start_timeout_s=float(args.start_timeout or 20.0),
                           reply_timeout_s=args.reply_timeout, data_wait_s=args.data_wait,
                           safe_u=args.safe_u, flush_every=int(args.flush_every or 1),
                           ready_file=args.ready_file, fifo=args.fifo, cpu=args.cpu,
                           spin_s=DEFAULT_SPIN_S if args.spin is None else float(args.spin))
    from dataclasses import replace

    addrs = {name: getattr(args, name) for name in ("data", "sync", "peer_data", "peer_sync")
             if getattr(args, name) is not None}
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
    from ..testbed.run import TestbedConfig, plan_ticks, run_testbed, write_results
    from ..testbed.signals import Forwarder, installed

    if args.no_auth and args.key_file:
        raise UsageError("--no-auth: cannot be combined with --key-file")
    scenario, key, plan = _testbed_common(args, None)
    if args.no_auth and key is not None:
        raise UsageError("--no-auth: $NCS_FSM_KEY is set; unset it or drop --no-auth")
    cfg = TestbedConfig(scenario, args.out, clock=args.clock, key=key, auth=not args.no_auth,
                        netns=args.netns, peer_timeout_s=args.peer_timeout,
                        reply_timeout_s=args.reply_timeout, fifo=args.fifo, pin=args.pin,
                        spin_s=args.spin)
    bar = _StepBar(plan_ticks(plan))
    try:
        res = run_testbed(cfg, progress=bar, plan=plan)
    except NetnsUnavailable as exc:
        print(f"error: --netns is not possible here: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except NetnsError as exc:
        print(f"error: --netns: {exc}", file=sys.stderr)
        return EXIT_FAIL
    finally:
        bar.close()
    _print_run(res, args)  # first: the files written after it cannot lose the result
    late = Forwarder()  # a signal while the files are written: recorded, they are finished
    wrote = EXIT_OK
    with installed(late):
        if args.out and res.t.size:
            from .outputs import written

            wrote = written(args.out, lambda: write_results(
                res, args.out, PAPER_J, title=f"real-time test-bed, Kp={res.scenario.get('kp')}, "
                f"Ki={res.scenario.get('ki')}"), "logs and figures", quiet=args.json)
        elif args.out and not args.json:
            print(f"logs written to {args.out}")
    return res.exit_code or wrote or (late.exit_code or EXIT_OK)


class _StepBar:
    """The progress bar of ``testbed run``, started at the first step (the nodes' start-up,
    a few seconds, would otherwise skew the ETA)."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if done <= 0:
                return
            from .progress import ProgressBar

            self.bar = ProgressBar("testbed run", self.total, "steps")
        self.bar.callback(done, total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _print_run(res: Any, args: argparse.Namespace) -> None:
    d = res.as_dict()
    if args.json:
        print(json.dumps(json_clean(d), allow_nan=False))
        return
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
    print(_rejected_line(d))
    print(_auth_line(d))


def cmd_testbed_linktest(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from ..testbed.linktest import run_linktest
    from ..testbed.netns import NetnsError, NetnsPair, NetnsUnavailable, run_linktest_in_netns
    from ..testbed.run import read_key

    try:
        key = read_key(args.key_file)
    except (OSError, ValueError) as exc:
        raise UsageError(f"--key-file: {exc}") from None
    if args.trace and args.netns:
        raise UsageError("--trace: not available with --netns yet (the log stays in the "
                         "namespace's process)")
    if args.trace:
        from .outputs import check_not_input, check_out_file

        check_out_file(args.trace, "--trace")  # before the packets are sent
        check_not_input(args.trace, "--trace", {"--key-file": args.key_file})
    arrivals: list[Any] = []
    try:
        if args.netns:
            with NetnsPair() as pair:
                res = run_linktest_in_netns(pair, args.rate, args.duration, key=key)
        else:
            res = run_linktest(args.rate, args.duration, mode=args.mode, key=key,
                               arrivals=arrivals)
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
    if args.trace:
        from ..chart.trace import trace_from_arrivals, write_trace_csv
        from .outputs import write_failure

        log = arrivals[0]
        try:
            write_trace_csv(args.trace, trace_from_arrivals(log.seqs, log.latencies_ns,
                                                            res.sent))
        except OSError as exc:
            print(write_failure("--trace", args.trace, exc), file=sys.stderr)
            return EXIT_FAIL
    return EXIT_OK


def cmd_testbed_stallcheck(args: argparse.Namespace) -> int:
    from ..testbed.stallcheck import available_cpus, run_stallcheck
    from .progress import ProgressBar

    period_ms = 1e3 / args.rate
    cpus = args.cpu or available_cpus()
    checks = len(cpus) + (1 if len(cpus) > 1 and not args.alone else 0)
    try:  # --duration is positive and every --cpu available (argparse): what is left is --cpu
        with ProgressBar("stallcheck", checks * args.duration, "s") as bar:
            reports = run_stallcheck(cpus, args.duration, together=not args.alone,
                                     progress=bar.callback)
    except ValueError as exc:
        raise UsageError(f"--cpu: {exc}") from None
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAIL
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


def cmd_testbed_replay(args: argparse.Namespace) -> int:
    from ..testbed.replay import replay

    res = replay(args.dir)  # ReplayError: one located line, exit 2 (cli/__init__.py)
    d = res.as_dict()
    if args.json:
        print(json.dumps(json_clean(d), allow_nan=False))
        return EXIT_OK if res.exact else EXIT_FAIL
    for line in replay_lines(d):
        print(line)
    if not res.exact:
        print(f"error: the replay does not reproduce the run: {d['mismatch'] or 'J differs'}",
              file=sys.stderr)
        return EXIT_FAIL
    return EXIT_OK


def replay_lines(d: dict[str, Any]) -> list[str]:
    """The text report of ``testbed replay``."""
    same = "reproduced" if d["exact"] else "NOT reproduced"
    diff = d["J_mean"] - d["J_real"]
    out = [f"J = {d['J_mean']:.6f} (ITAE {d['ITAE']:.6f}, ISCO {d['ISCO']:.6f}) replayed; "
           f"real-time J {d['J_real']:.6f} {same} (difference {diff:.3g}), "
           f"{sum(d['steps'].values())} node steps"]
    gap = d["J_gap"]
    rel = f" ({gap / d['J_ideal']:+.2%})" if d["J_ideal"] else ""
    out.append(f"ideal offline run of seed {d['seed']}: J = {d['J_ideal']:.6f}; the real run is "
               f"{gap:+.6f}{rel} from it")
    why = [f"{d['late_replies']} late replies", f"{d['overruns']} overruns"]
    why += [f"{d[k]} {k.replace('_', ' ')}" for k in ("data_timeouts", "missed_pulses") if d[k]]
    for lab, ln in d["links"].items():
        why.append(f"{lab} ({ln['src']} -> {ln['dst']}) {ln['late']} of {ln['applied']} "
                   f"packets applied late" + (f" (up to {ln['max_lag']} step"
                                              f"{'s' if ln['max_lag'] > 1 else ''})"
                                              if ln["late"] else ""))
    part = d["parted_at"]
    why.append("the run equals the ideal one" if part is None else
               f"the runs part at step {part} (t = {part * d['base_step']:g} s)")
    out.append("why: " + "; ".join(why))
    return out


SPIN_HELP = ("busy-wait this last part of every wait for the deadline instead of sleeping "
             "(default 0.0005; 0: sleep only)")


def add_commands(sub: Any) -> None:
    tb = sub.add_parser("testbed", help="real-time test-bed: plant and controller nodes over UDP",
                        epilog=examples(
        ("ncs-fsm testbed run --seed 3 --out out/rt", "both nodes here, logs merged, J"),
        ("ncs-fsm testbed linktest --rate 100 --duration 10", "loss, latency, jitter"),
        ("ncs-fsm testbed stallcheck --duration 10", "how long a busy CPU is held off")))
    tsub = tb.add_subparsers(dest="testbed_command", required=True, parser_class=_Parser,
                             metavar="COMMAND")
    for node, text in (("plant", "the plant node (master: own clock, sends the pulse)"),
                       ("controller", "the controller node (slave: stepped by the pulse)")):
        p = tsub.add_parser(node, help=text, epilog=examples(
            (f"ncs-fsm testbed {node} --config {node}.yaml", "options from a file"),
            (f"ncs-fsm testbed {node} --out out/{node} --key-file key.hex",
             "start the other node the same way; `testbed run` does both")))
        add_scenario_options(p)
        p.set_defaults(func=cmd_testbed_node, node=node)
        p.add_argument("--config", metavar="FILE", type=_path,
                       help="JSON/YAML file with these options")
        for opt in ("data", "sync", "peer-data", "peer-sync"):
            p.add_argument(f"--{opt}", type=_hostport, metavar="HOST:PORT",
                           help=f"{opt.replace('-', ' ')} socket (default 127.0.0.1, fixed port)")
        p.add_argument("--clock", choices=("wall", "simulated"), default=None,
                       help="wall: steps paced in real time; simulated: no pacing, as fast as "
                       "the lock-step goes (default: wall)")
        p.add_argument("--peer-timeout", type=_seconds, help="peer silent this long (s): stop "
                       "(default: 1)")
        p.add_argument("--start-timeout", type=_seconds, help="wait for the peer at start (s) "
                       "(default: 20)")
        p.add_argument("--reply-timeout", type=_seconds, help="plant: wait for the reply "
                       "this long (s) after the deadline (default: half a step)")
        p.add_argument("--data-wait", type=_seconds, help="controller: wait for the data of "
                       "a pulse at most this long (s) (default: half a step)")
        p.add_argument("--safe-u", type=_number, help="plant: input held when the controller "
                       "is lost (default: its last value)")
        p.add_argument("--flush-every", type=_positive_int, help="flush the log every N steps "
                       "(default: 1)")
        p.add_argument("--ready-file", help=argparse.SUPPRESS)
        p.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                       help="run with SCHED_FIFO priority PRIO (needs root)")
        p.add_argument("--cpu", type=_cpu, metavar="N", help="pin the node to CPU N")
        p.add_argument("--spin", type=_seconds0, metavar="SECONDS", help=SPIN_HELP)
        p.add_argument("--no-network", action="store_true", help="links replaced by wires")
        p.add_argument("--key-file", type=_path,
                       help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
        p.add_argument("--key-fd", type=_fd, metavar="N", help="read the HMAC key (raw bytes) "
                       "from inherited file descriptor N, to its end (how testbed run hands "
                       "each node its key)")
        p.set_defaults(config_types=config_types(p))
    r = tsub.add_parser("run", help="run both nodes here, merge the logs, compute J",
                        epilog=examples(
        ("ncs-fsm testbed run --seed 3 --out out/rt", "the paper loop in real time"),
        ("ncs-fsm testbed run --no-network --clock simulated", "lossless and unpaced"),
        ("ncs-fsm testbed run --netns --fifo 50", "two namespaces, real-time priority (root)")))
    add_scenario_options(r)
    r.add_argument("--no-network", action="store_true", help="links replaced by wires")
    r.add_argument("--netns", action="store_true", help="the nodes in two network namespaces "
                   "joined by a veth pair (needs root)")
    r.add_argument("--clock", choices=("wall", "simulated"), default="wall",
                   help="simulated: no pacing, as fast as the lock-step goes")
    r.add_argument("--peer-timeout", type=_seconds, default=1.0,
                   help="a node whose peer is silent this long (s) stops")
    r.add_argument("--reply-timeout", type=_seconds, default=None,
                   help="plant: wait for the reply this long (s) after the deadline (default: "
                   "half a step)")
    r.add_argument("--key-file", type=_path, help="shared HMAC key (hex or raw; else "
                   "$NCS_FSM_KEY; "
                   "default: a fresh random key for this run)")
    r.add_argument("--no-auth", action="store_true", help="run keyless: no HMAC tags (see "
                   "docs/testbed.md for what that leaves open)")
    r.add_argument("--fifo", type=_positive_int, metavar="PRIO",
                   help="both nodes with SCHED_FIFO priority PRIO (needs root)")
    r.add_argument("--spin", type=_seconds0, metavar="SECONDS", help=SPIN_HELP)
    r.add_argument("--pin", action=argparse.BooleanOptionalAction, default=True,
                   help="pin the plant node to the last CPU and the controller node to the "
                   "first, where there are two or more")
    r.set_defaults(func=cmd_testbed_run)
    rp = tsub.add_parser("replay", help="re-simulate a finished testbed run from its logs: "
                         "the real-time J exactly, and why it differs from the ideal run",
                         epilog=examples(
        ("ncs-fsm testbed replay out/rt", "J replayed, ideal J, late packets per link"),
        ("ncs-fsm testbed replay out/rt --json", "as one JSON object (J_mean as simulate)")))
    rp.add_argument("dir", metavar="DIR", type=_path, help="the --out directory of a testbed run")
    rp.add_argument("--json", action="store_true", help="print the result as one JSON object")
    rp.set_defaults(func=cmd_testbed_replay)
    lt = tsub.add_parser("linktest", help="continuous packets: loss, one-way latency, jitter",
                         epilog=examples(
        ("ncs-fsm testbed linktest --rate 100 --duration 10", "over loopback"),
        ("ncs-fsm testbed linktest --netns --json", "across a veth pair (root), as JSON"),
        ("ncs-fsm testbed linktest --trace link.csv", "per packet, for chart from-trace")))
    lt.add_argument("--rate", type=_rate, default=100.0, help="packets per second")
    lt.add_argument("--duration", type=_seconds, default=5.0, help="seconds")
    lt.add_argument("--mode", choices=("thread", "process"), default="process",
                    help="where the receiver runs: a thread of this process or a process of "
                    "its own")
    lt.add_argument("--netns", action="store_true", help="across a veth between namespaces")
    lt.add_argument("--key-file", type=_path,
                    help="shared HMAC key (hex or raw; else $NCS_FSM_KEY)")
    lt.add_argument("--json", action="store_true", help="print the result as one JSON object")
    lt.add_argument("--trace", metavar="CSV", type=_path, help="write one row per packet sent here "
                    "(seq,lost,delay_s), for ncs-fsm chart from-trace")
    lt.set_defaults(func=cmd_testbed_linktest)
    sc = tsub.add_parser("stallcheck", help="how long the machine holds a busy CPU off: "
                         "the floor under any real-time step", epilog=examples(
        ("ncs-fsm testbed stallcheck --duration 10", "every CPU, alone then together"),
        ("ncs-fsm testbed stallcheck --alone --rate 1000 --json", "each CPU alone, 1 kHz step")))
    sc.add_argument("--duration", type=_seconds, default=10.0, help="seconds per check")
    sc.add_argument("--rate", type=_rate, default=100.0,
                    help="step rate whose period the gaps are compared with (Hz)")
    sc.add_argument("--cpu", type=_cpu, action="append", metavar="N",
                    help="check CPU N (repeatable; default: every CPU available)")
    sc.add_argument("--alone", action="store_true",
                    help="only one CPU at a time (skip the check of all CPUs at once)")
    sc.add_argument("--json", action="store_true", help="print the checks as one JSON object")
    sc.set_defaults(func=cmd_testbed_stallcheck)
