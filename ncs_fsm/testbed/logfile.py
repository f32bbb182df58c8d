"""Streaming per-step logs of the test-bed nodes (paper section III-E, the xPC data logger).

Each node writes one CSV file, ``<node>.csv``, a row per step, as it goes: the header first,
then every row is handed to the operating system (``flush``) every ``flush_every`` steps (1 by
default), so a crash, ``kill -9`` or Ctrl-C loses nothing already stepped -- at most the rows of
the last ``flush_every - 1`` steps with a larger setting.  Floats are written with ``repr``
(shortest round-trip form), so reading the file back gives the exact doubles: the merged
real-time signals can be compared bit for bit with an offline simulation.

Columns (:func:`node_columns`): ``k`` (step), ``t`` (= k h), the node's logged signals, per
incoming cross link ``rx.<label>`` (DATA messages applied this step) and ``late.<label>``
(of which sent in an earlier step) and ``step.<label>`` (the step in which the message the
``udp_in`` newly holds in this step was sent, -1 if none: what :mod:`ncs_fsm.testbed.replay`
re-applies), per link of network charts ``<link>.sent``,
``.dropped``, ``.discarded``, ``.received`` (cumulative packet counts of the link probe, as in
:func:`ncs_fsm.simulate.link_stats`) and ``<link>.delay`` (delay in seconds of the packet
leaving the delay stage this step, NaN if none), then ``rejected`` (datagrams discarded so
far), ``tet_ms``, ``lateness_ms``, ``wait_ms`` (time waiting for the peer), ``late_reply``
(the master's reply deadline passed) and ``overrun``.  On the master, lateness is wake-up
time minus the step's absolute deadline, TET the step from wake-up to the end of the
updates (it includes ``wait_ms``, the wait for the slave's reply), an overrun a step that
ended after the next deadline.  On the slave, lateness is the start of the step minus the
arrival of its pulse, TET the step itself (including ``wait_ms``, the wait for the master's
data), an overrun a step that ended more than one base step after its pulse.

:func:`read_log` loads a file back as named float arrays (a torn last line, from a process
killed while writing, is dropped); :func:`write_mat` converts logs to a MATLAB .mat file.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from typing import IO, Any

import numpy as np
import scipy.io

from ..blocks.probe import LinkProbe

TIMING_COLUMNS = ("rejected", "tet_ms", "lateness_ms", "wait_ms", "late_reply", "overrun")
PROBE_FIELDS = ("sent", "dropped", "discarded", "received", "delay")


def _fmt(x: Any) -> str:
    if isinstance(x, bool | np.bool_):
        return "1" if x else "0"
    if isinstance(x, int | np.integer):
        return str(int(x))
    return float(x).__repr__()


class StepLog:
    """A CSV file written row by row; a context manager."""

    def __init__(self, path: str, columns: Sequence[str], flush_every: int = 1) -> None:
        if flush_every < 1:
            raise ValueError("flush_every must be >= 1")
        self.path = path
        self.columns = tuple(columns)
        self.flush_every = int(flush_every)
        self.rows = 0
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._fh: IO[str] | None = open(path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()

    def write(self, row: Sequence[Any]) -> None:
        if self._fh is None:
            raise ValueError("log is closed")
        if len(row) != len(self.columns):
            raise ValueError(f"row has {len(row)} values, the log {len(self.columns)} columns")
        self._fh.write(",".join(_fmt(x) for x in row) + "\n")
        self.rows += 1
        if self.rows % self.flush_every == 0:
            self._fh.flush()

    def flush(self) -> None:
        if self._fh is not None:
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None

    def __enter__(self) -> StepLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# bytes of one node log read back (limit max_log_bytes): a run of max_horizon_steps steps of a
# few dozen columns
MAX_LOG_BYTES = 1024 * 1024 * 1024


def read_log(path: str) -> dict[str, np.ndarray]:
    """Columns of a node log as float arrays (empty cells and ``nan`` are NaN). The file is read
    as every file a user names is (:mod:`ncs_fsm.userfile`: a regular file, at most
    :data:`MAX_LOG_BYTES`); a cell that is not a number is a LoadError at its line."""
    from ..errors import Diagnostic, LoadError
    from ..userfile import read_text

    text = read_text(path, MAX_LOG_BYTES, "max_log_bytes", "the log is larger", regular=True)
    complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
    try:
        # lines end at \n, \r or \r\n only (str.splitlines also splits at \x0c, \u2028 and
        # others, which cut a row in two: a cell read as empty, the rest dropped)
        rows = list(csv.reader(io.StringIO(complete, newline="")))
    except csv.Error as exc:
        raise LoadError([Diagnostic(path, 0, "", f"not a node log: {exc}")]) from None
    if not rows:
        return {}
    names, data = rows[0], [(i, r) for i, r in enumerate(rows[1:], start=2)
                            if len(r) == len(rows[0])]
    out = {}
    for j, n in enumerate(names):
        try:
            out[n] = np.array([float(r[j]) if r[j] != "" else np.nan for _, r in data],
                              dtype=np.float64)
        except ValueError:
            line, cell = next((ln, r[j]) for ln, r in data if not _number(r[j]))
            raise LoadError([Diagnostic(path, line, n, f"not a number: {cell[:40]!r}")]) \
                from None
    return out


def _number(cell: str) -> bool:
    try:
        float(cell or "nan")
    except ValueError:
        return False
    return True


def write_mat(path: str, tables: Mapping[str, Mapping[str, np.ndarray]],
              meta: Mapping[str, Any] | None = None) -> str:
    """Write ``{node: {column: array}}`` (and ``meta``) as a MATLAB .mat file."""
    mat: dict[str, Any] = {name.replace(".", "_"): {c.replace(".", "_"): v
                                                     for c, v in cols.items()}
                           for name, cols in tables.items()}
    if meta:
        mat["meta"] = {k: ("" if v is None else v) for k, v in meta.items()}
    scipy.io.savemat(path, mat, long_field_names=True, do_compression=True)
    return path


class ProbeCounter:
    """Per-step cumulative packet counts of one link probe (lane 0)."""

    def __init__(self, link: str, probe: LinkProbe, base_step: float) -> None:
        self.link, self.probe, self.h = link, probe, base_step
        self.left_delay = -1  # stage-1 departures already looked at

    def columns(self) -> list[str]:
        return [f"{self.link}.{f}" for f in PROBE_FIELDS]

    def values(self, k: int) -> list[Any]:
        p = self.probe
        c = p.count[:, 0]  # the probe's running counts of lane 0: sent, then after each stage
        stages = c.size - 1
        delay = float("nan")
        if stages >= 2:
            discarded = int(c[stages - 1] - c[stages])
            if c[2] != self.left_delay:  # a packet left the delay stage: find it (rare)
                self.left_delay = int(c[2])
                now = np.flatnonzero(p.seen[1, 0] == k)
                if now.size:
                    delay = float((k - p.seen[0, 0, now]).max() * self.h)
        else:
            discarded = 0
        return [int(c[0]), int(c[0] - c[1]), discarded, int(c[stages]), delay]


def stats_ms(values_ns: Sequence[int]) -> dict[str, float]:
    """Median, p99 and max of nanosecond samples, in milliseconds (NaN when empty)."""
    if len(values_ns) == 0:
        return {"median": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(values_ns, dtype=np.int64).astype(np.float64) / 1e6
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def node_columns(signals: Sequence[str], rx_labels: Sequence[str],
                 probes: Sequence[ProbeCounter]) -> list[str]:
    cols = ["k", "t", *signals]
    for lab in rx_labels:
        cols += [f"rx.{lab}", f"late.{lab}", f"step.{lab}"]
    for pc in probes:
        cols += pc.columns()
    return cols + list(TIMING_COLUMNS)
