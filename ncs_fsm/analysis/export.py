"""Write a simulation's logs: signals and per-packet records as CSV and as a MATLAB .mat file."""

from __future__ import annotations

import csv
import math
import os
from typing import Any

import numpy as np
import scipy.io

from ..blocks.probe import PacketTrace


def json_plain(x: Any) -> Any:
    """Plain JSON values: tuples become lists, numpy scalars Python numbers, NaN and infinities
    null (so ``json.dumps(..., allow_nan=False)`` always works)."""
    if isinstance(x, dict):
        return {str(k): json_plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def packet_table(name: str, tr: PacketTrace, run: int = 0) -> dict[str, np.ndarray]:
    """One row per packet sent on link ``name`` in kept run ``run``: times in seconds (NaN when
    never reached) and the drop / discard / receive flags."""
    sent = tr.sent[run]
    idx = np.flatnonzero(sent >= 0)
    h = tr.base_step
    out: dict[str, np.ndarray] = {"seq": idx.astype(np.int64), "sent_t": sent[idx] * h}
    for i, stage in enumerate(tr.stages):
        seen = tr.seen[i, run, idx]
        out[f"{stage}_t"] = np.where(seen >= 0, seen * h, np.nan)
    r0 = tr.seen[0, run, idx] >= 0
    last = tr.seen[-1, run, idx] >= 0
    out["dropped"] = (~r0).astype(np.int64)
    judged = tr.judged()[run, idx]
    if len(tr.stages) >= 2:
        s1 = tr.seen[1, run, idx]
        out["delay"] = np.where((s1 >= 0) & r0, (s1 - tr.seen[0, run, idx]) * h, np.nan)
        out["discarded"] = (judged & ~last).astype(np.int64)
    out["received"] = last.astype(np.int64)
    out["in_flight"] = (r0 & ~last & ~judged).astype(np.int64)
    return out


def signal_table(t: np.ndarray, signals: dict[str, np.ndarray], run: int = 0
                 ) -> dict[str, np.ndarray]:
    table = {"t": t}
    table.update({k: v[run] for k, v in signals.items()})
    return table


def write_csv(path: str, table: dict[str, np.ndarray]) -> None:
    names = list(table)
    cols = [np.asarray(table[n]) for n in names]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*cols, strict=True):
            w.writerow([_fmt(x) for x in row])


def _fmt(x: Any) -> str:
    if isinstance(x, np.integer | int):
        return str(int(x))
    v = float(x)
    return "" if np.isnan(v) else repr(v)


def read_csv(path: str) -> dict[str, np.ndarray]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    names, data = rows[0], rows[1:]
    return {n: np.array([float(r[i]) if r[i] != "" else np.nan for r in data])
            for i, n in enumerate(names)}


def write_outputs(out_dir: str, t: np.ndarray, signals: dict[str, np.ndarray],
                  traces: dict[str, PacketTrace], per_run: dict[str, np.ndarray],
                  meta: dict[str, Any]) -> list[str]:
    """signals.csv, packets_<link>.csv, runs.csv and ncs_run.mat in ``out_dir``; returns paths."""
    os.makedirs(out_dir, exist_ok=True)
    written = []
    sig = signal_table(t, signals) if signals and next(iter(signals.values())).shape[0] else \
        {"t": t}
    p = os.path.join(out_dir, "signals.csv")
    write_csv(p, sig)
    written.append(p)
    mat: dict[str, Any] = {"signals": sig, "runs": per_run,
                           "meta": {k: ("" if v is None else v) for k, v in meta.items()}}
    packets: dict[str, Any] = {}
    for name, tr in traces.items():
        table = packet_table(name, tr)
        p = os.path.join(out_dir, f"packets_{name}.csv")
        write_csv(p, table)
        written.append(p)
        packets[name] = table
    mat["packets"] = packets
    p = os.path.join(out_dir, "runs.csv")
    write_csv(p, {"run": np.arange(next(iter(per_run.values())).size), **per_run})
    written.append(p)
    p = os.path.join(out_dir, "ncs_run.mat")
    scipy.io.savemat(p, mat, long_field_names=True, do_compression=True)
    written.append(p)
    return written
