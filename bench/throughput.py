"""Realisations per second of the paper loop: interpreted, batch and compiled engines, hand-written.

Side by side in one run, each measurement in its own fresh subprocess (so its peak memory is its
own):

* the interpreted engine, one realisation per run (``--interp-runs`` repeats);
* the batch engine at 1, 100, 1000 and 10,000 lanes;
* the compiled engine (``engine="compiled"``, numba) at the same lane counts, on one core, and
  with its lanes in parallel over 2 threads (``NCS_FSM_THREADS=2``) at 1000 lanes and above;
  its compile time is printed apart, as two figures: cold (a compile into a fresh, empty cache
  directory) and cached (a fresh process loading the machine code from the cache). The cache is
  warmed in a step of its own first (a process that compiles the diagram's code into the cache
  if it is not there yet, e.g. after a change of the engine), so that no measurement after it
  compiles; that step's time is printed too;
* ``bench/handwritten.py`` (the paper loop written directly in numpy, the practical limit) at the
  same lane counts and on the same run seeds (the mean J column shows they agree);
* ``bench/handwritten_tick.py``: the same by hand, but with the network stepped at every tick as
  a chart engine does (no timing computed up front): a hand-written numpy per-tick reference.
  Its rate and the batch engine's ratio to it are printed at 1000 lanes and above, with a
  comparison of its mean J with the batch engine's (per realisation, the tests check it).

A realisation is 30 s of simulated time at the 0.01 s base step (3000 ticks). The engines are
timed as the tuner calls them: ``ncs_fsm.diagram.schedule.run(diagram, seeds, keep=0)`` on a
diagram built once (block start, 3000 ticks and the results, i.e. cost and packet traces; the
one-off diagram build is excluded and printed separately). The hand-written loop is timed from
the seeds to J. Every figure is the median over repeats, after a one-lane warm-up run.

Peak memory is ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` of the measurement's subprocess
(whole process: interpreter, imports, diagram, all repeats), with the baseline of a subprocess
that only imports and builds the diagram.

    python bench/throughput.py            # full: 5 repeats (3 at 10,000 lanes), a few minutes
    python bench/throughput.py --quick    # 1 repeat, no 10,000-lane figures, under a minute

Because this VM's single-thread speed drifts by up to ~1.8x over seconds (host contention the
guest cannot see), the compiled engine is also measured *paired*: at 1000 lanes and above, one
subprocess runs the hand-written loop and the compiled engine on 1 and on 2 threads interleaved,
repeat by repeat (at least 7 repeats, the order rotating), and prints the median and range of the
per-repeat ratios. The 2-thread speed-up and the last line come from these paired figures.

The last two lines are ``ratio batch/hand-written at 1000 lanes: X`` and
``ratio compiled/hand-written at 1000 lanes: X`` (X = engine rate / hand rate, one core; the
compiled ratio is the paired median).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (str(ROOT), str(HERE)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

HORIZON = 30.0
LANES = (1, 100, 1000, 10_000)
MACHINE_NOTE = ("machine: shared 2-core VM; other jobs run concurrently, so the figures are "
                "noisy (a few tens of per cent between runs)")


@dataclass(frozen=True)
class Measurement:
    kind: str
    lanes: int
    seconds: tuple[float, ...]  # one per repeat
    peak_rss_mib: float
    build_s: float
    mean_j: float
    warm_s: float = 0.0  # the one-lane warm-up (the compiled engine: compile or cached load)

    @property
    def median_s(self) -> float:
        return statistics.median(self.seconds)

    @property
    def rate(self) -> float:
        return self.lanes / self.median_s


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def worker(kind: str, lanes: int, repeats: int, horizon: float) -> dict[str, Any]:
    """One measurement, run inside its own subprocess."""
    import numpy as np

    from ncs_fsm.diagram.build import build
    from ncs_fsm.diagram.schedule import run
    from ncs_fsm.engine.random import derive_seeds
    from ncs_fsm.simulate import load

    build_s = 0.0
    if kind in ("batch", "interpreted", "baseline", "compiled", "compiled2", "cold", "paired"):
        t0 = time.perf_counter()
        engine = {"interpreted": "interpreted", "batch": "batch", "baseline": "batch"}.get(
            kind, "compiled")
        d = build(load(), engine=engine, horizon=horizon)
        build_s = time.perf_counter() - t0
    if kind == "baseline":
        return {"seconds": [], "rss": _peak_rss_mib(), "build_s": build_s, "mean_j": 0.0}
    if kind == "cold":  # compile into an empty cache (the environment names a fresh directory)
        from ncs_fsm.engine.jit.run import compile_diagram

        return {"seconds": [compile_diagram(d)], "rss": _peak_rss_mib(),
                "build_s": build_s, "mean_j": 0.0}

    if kind == "paired":
        return _paired(d, lanes, repeats, horizon, build_s)
    if kind == "hand":
        from handwritten import run_handwritten

        def once(seeds: list[int]) -> Any:
            return run_handwritten(seeds, horizon=horizon).J
    elif kind == "tick":
        from handwritten_tick import run_handwritten_tick

        def once(seeds: list[int]) -> Any:
            return run_handwritten_tick(seeds, horizon=horizon)
    else:
        def once(seeds: list[int]) -> Any:
            raw = run(d, seeds, keep=0)
            assert raw.cost is not None
            return raw.cost.J

    t0 = time.perf_counter()
    once(derive_seeds(12345, 1))  # warm-up: lazy imports, chart compilation caches
    warm_s = time.perf_counter() - t0
    times, mean_j = [], 0.0
    for r in range(repeats):
        seeds = derive_seeds(r, lanes)  # repeat r uses the same seeds for every kind
        t0 = time.perf_counter()
        j = once(seeds)
        times.append(time.perf_counter() - t0)
        if r == 0:
            mean_j = float(np.mean(j))
    return {"seconds": times, "rss": _peak_rss_mib(), "build_s": build_s, "mean_j": mean_j,
            "warm_s": warm_s}


def _paired(d: Any, lanes: int, repeats: int, horizon: float, build_s: float) -> dict[str, Any]:
    """The hand-written loop and the compiled engine on 1 and on 2 threads, interleaved in one
    process (the order rotates every repeat): this VM's single-thread speed drifts by up to ~1.8x
    over seconds, so only figures taken side by side, repeat by repeat, give a fair ratio."""
    from handwritten import run_handwritten

    from ncs_fsm.engine.jit.run import run_compiled
    from ncs_fsm.engine.random import derive_seeds

    def hand(seeds: list[int]) -> None:
        run_handwritten(seeds, horizon=horizon)

    def comp(threads: int) -> Any:
        return lambda seeds: run_compiled(d, seeds, keep=0, threads=threads)

    runs = {"hand": hand, "compiled": comp(1), "compiled2": comp(2)}
    t0 = time.perf_counter()
    for f in runs.values():
        f(derive_seeds(12345, 1))  # warm-up
    warm_s = time.perf_counter() - t0
    order = list(runs)
    times: dict[str, list[float]] = {k: [] for k in runs}
    for r in range(repeats):
        seeds = derive_seeds(r, lanes)
        for k in order[r % 3:] + order[:r % 3]:
            t0 = time.perf_counter()
            runs[k](seeds)
            times[k].append(time.perf_counter() - t0)
    return {"seconds": [], "times": times, "rss": _peak_rss_mib(), "build_s": build_s,
            "mean_j": 0.0, "warm_s": warm_s}


@dataclass(frozen=True)
class Paired:
    """Per-repeat ratios of interleaved runs (see :func:`_paired`)."""

    lanes: int
    times: dict[str, list[float]]

    def _ratios(self, num: str, den: str) -> list[float]:
        return [a / b for a, b in zip(self.times[num], self.times[den], strict=True)]

    @property
    def comp_over_hand(self) -> float:  # rate ratio = time ratio inverted
        return statistics.median(self._ratios("hand", "compiled"))

    @property
    def speed_up(self) -> float:
        return statistics.median(self._ratios("compiled", "compiled2"))

    def spread(self, num: str, den: str) -> str:
        r = self._ratios(num, den)
        return f"{min(r):.2f}-{max(r):.2f}"


def measure_paired(lanes: int, repeats: int, horizon: float) -> Paired:
    return Paired(lanes, _worker("paired", lanes, repeats, horizon)["times"])


def measure(kind: str, lanes: int, repeats: int, horizon: float) -> Measurement:
    data = _worker(kind, lanes, repeats, horizon)
    return Measurement(kind, lanes, tuple(data["seconds"]), data["rss"], data["build_s"],
                       data["mean_j"], data.get("warm_s", 0.0))


def _worker(kind: str, lanes: int, repeats: int, horizon: float) -> dict[str, Any]:
    """What a worker process of ``kind`` reports (its last line of output, JSON)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", kind, str(lanes),
           str(repeats), repr(horizon)]
    env = dict(os.environ)
    env["NCS_FSM_THREADS"] = "2" if kind == "compiled2" else "1"
    tmp = None
    if kind == "cold":
        import tempfile

        tmp = tempfile.TemporaryDirectory(prefix="ncs-fsm-cold-")
        env["NCS_FSM_CACHE_DIR"] = tmp.name
        env["NUMBA_CACHE_DIR"] = os.path.join(tmp.name, "numba")
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=str(ROOT),
                          env=env)
    if tmp is not None:
        tmp.cleanup()
    if proc.returncode != 0:
        raise RuntimeError(f"worker {kind} {lanes} failed:\n{proc.stderr}")
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def _fmt_rate(m: Measurement) -> str:
    return f"{m.rate:10.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="1 repeat, lane counts 1, 100, 1000 only, 1 interpreted run")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per figure (median)")
    ap.add_argument("--repeats-large", type=int, default=3,
                    help="repeats of the batch engine at 10,000 lanes")
    ap.add_argument("--interp-runs", type=int, default=5,
                    help="interpreted realisations (one per repeat)")
    ap.add_argument("--no-cold", action="store_true",
                    help="skip the cold compile of the compiled engine (a minute or more)")
    ap.add_argument("--worker", nargs=4, metavar=("KIND", "LANES", "REPEATS", "HORIZON"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        kind, lanes, repeats, horizon = args.worker
        print(json.dumps(worker(kind, int(lanes), int(repeats), float(horizon))))
        return 0

    lanes_list = LANES[:3] if args.quick else LANES
    reps = 1 if args.quick else args.repeats
    reps_large = 1 if args.quick else args.repeats_large
    n_interp = 1 if args.quick else args.interp_runs

    started = time.perf_counter()
    base = measure("baseline", 1, 0, HORIZON)
    interp = measure("interpreted", 1, n_interp, HORIZON)
    cold = None if args.no_cold else measure("cold", 1, 0, HORIZON)
    # the compiled engine's code into the shared cache (compiles it where the engine changed),
    # then a fresh process's load of it from the cache: no later measurement compiles
    warm = measure("compiled", 1, 0, HORIZON)
    cached = measure("compiled", 1, 0, HORIZON)
    rows: list[tuple[Measurement, Measurement]] = []
    comp: dict[int, tuple[Measurement, Measurement | None]] = {}
    ticked: list[tuple[Measurement, Measurement]] = []
    paired: list[Paired] = []
    for n in lanes_list:
        r = reps_large if n >= 10_000 else reps
        b = measure("batch", n, r, HORIZON)
        c = measure("compiled", n, r, HORIZON)
        c2 = measure("compiled2", n, r, HORIZON) if n >= 1000 else None
        h = measure("hand", n, reps, HORIZON)
        rows.append((b, h))
        comp[n] = (c, c2)
        if n >= 1000:
            ticked.append((b, measure("tick", n, reps, HORIZON)))
            paired.append(measure_paired(n, max(7, r), HORIZON))
    wall = time.perf_counter() - started

    print(f"paper loop throughput: {HORIZON:g} s of simulated time per realisation, base step "
          f"0.01 s ({int(round(HORIZON / 0.01))} ticks), kp 0.1563 ki 0.0939, p_drop 0.1, "
          "delay_max 0.2")
    print(MACHINE_NOTE)
    print("timing: median over repeats of schedule.run(diagram, seeds, keep=0) (engines), "
          "run_handwritten(seeds) (hand-written) or run_handwritten_tick(seeds) (per tick), "
          "after a one-lane warm-up; numpy threads = 1")
    print("memory: peak RSS (getrusage ru_maxrss) of a fresh subprocess per measurement "
          f"(imports + build + all repeats); baseline (imports + batch diagram build only): "
          f"{base.peak_rss_mib:.0f} MiB")
    print(f"diagram build (excluded from the rates): batch {rows[0][0].build_s:.2f} s, "
          f"interpreted {interp.build_s:.2f} s")
    print()
    print(f"interpreted engine, 1 lane: {interp.rate:.2f} realisations/s "
          f"({interp.median_s:.3f} s per realisation, median of {len(interp.seconds)}), "
          f"peak RSS {interp.peak_rss_mib:.0f} MiB, mean J {interp.mean_j:.6f}")
    print()
    print(f"{'lanes':>6} | {'batch real/s':>12} {'s/run':>8} {'RSS MiB':>8} {'reps':>4} | "
          f"{'hand real/s':>12} {'s/run':>8} {'RSS MiB':>8} {'reps':>4} | {'batch/hand':>10} | "
          f"{'mean J batch':>12} {'mean J hand':>12}")
    for b, h in rows:
        print(f"{b.lanes:>6} | {b.rate:12.1f} {b.median_s:8.3f} {b.peak_rss_mib:8.0f} "
              f"{len(b.seconds):>4} | {h.rate:12.1f} {h.median_s:8.3f} {h.peak_rss_mib:8.0f} "
              f"{len(h.seconds):>4} | {b.rate / h.rate:10.3f} | {b.mean_j:12.6f} "
              f"{h.mean_j:12.6f}")
    print()
    print("compiled engine (numba; the blocks and the charts' ticks of a lane in one compiled "
          "loop):")
    cold_s = f"{cold.seconds[0]:.1f} s" if cold is not None else "not measured (--no-cold)"
    print(f"compile time, cold (a fresh process, empty cache): {cold_s}")
    print(f"compile time, cached (a fresh process loading the code from the warmed cache; "
          f"includes its one-lane first run): {cached.warm_s:.2f} s")
    print(f"(the warm-up step before them, which fills the cache where the code is not in it "
          f"yet: {warm.warm_s:.2f} s)")
    print(f"{'lanes':>6} | {'real/s':>10} {'s/run':>8} {'RSS MiB':>8} {'reps':>4} | "
          f"{'2 threads':>10} {'speed-up':>8} | {'comp/hand':>9} {'comp/batch':>10} | "
          f"{'mean J compiled':>15}")
    for b, h in rows:
        c, c2 = comp[b.lanes]
        par = f"{c2.rate:10.1f} {c2.rate / c.rate:8.2f}" if c2 is not None else f"{'-':>10} " \
            f"{'-':>8}"
        same = "" if c.mean_j == b.mean_j else "  (mean J DIFFERS from batch)"
        print(f"{c.lanes:>6} | {c.rate:10.1f} {c.median_s:8.3f} {c.peak_rss_mib:8.0f} "
              f"{len(c.seconds):>4} | {par} | {c.rate / h.rate:9.3f} {c.rate / b.rate:10.2f} | "
              f"{c.mean_j:15.6f}{same}")
    print()
    print("hand-written with the network stepped every tick (bench/handwritten_tick.py), a numpy "
          "per-tick reference:")
    hand = {h.lanes: h for _, h in rows}
    for b, t in ticked:
        same = "mean J = batch's" if t.mean_j == b.mean_j else f"mean J DIFFERS: {t.mean_j!r}"
        print(f"{b.lanes:>6} lanes: {t.rate:8.1f} real/s ({t.median_s:.3f} s/run, "
              f"{len(t.seconds)} reps, {t.peak_rss_mib:.0f} MiB); batch/per-tick "
              f"{b.rate / t.rate:.3f}, per-tick/hand {t.rate / hand[b.lanes].rate:.3f}; {same}")
    print()
    print("side by side (one process per lane count; hand-written, compiled on 1 thread and on 2 "
          "threads interleaved, the order rotating every repeat; median and range of the "
          "per-repeat ratios):")
    for p in paired:
        print(f"{p.lanes:>6} lanes, {len(p.times['hand'])} repeats: compiled/hand "
              f"{p.comp_over_hand:.3f} (range {p.spread('hand', 'compiled')}), 2-thread speed-up "
              f"{p.speed_up:.2f} (range {p.spread('compiled', 'compiled2')})")
    print()
    print(f"(benchmark wall time {wall:.0f} s)")
    b1000, h1000 = next((b, h) for b, h in rows if b.lanes == 1000)
    p1000 = next(p for p in paired if p.lanes == 1000)
    print(f"ratio batch/hand-written at 1000 lanes: {b1000.rate / h1000.rate:.3f}")
    print(f"ratio compiled/hand-written at 1000 lanes: {p1000.comp_over_hand:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
