"""Progress of long commands on stderr, with tqdm.

On a terminal: a tqdm bar (shown once the work has taken over 1 s, redrawn at most twice a
second) with the elapsed time and an ETA. Off a terminal (a log file, a pipe, CI): one plain line
every ``interval`` seconds (default 5 s, environment variable ``NCS_FSM_PROGRESS_INTERVAL``),
the first after ``interval`` seconds, and a last line when the work ends, e.g.::

    simulate: 40 % (400/1000 runs), 0:05 elapsed, ETA 0:07

The ETA reads ``?`` until 2 % of the work is done. Work that ends before the first line is
due prints nothing. ``NCS_FSM_PROGRESS=0`` turns progress off. Progress goes to stderr only,
so ``--json`` output on stdout stays clean.

Library code does not print: it takes a ``progress(done, total)`` callback, and
:meth:`ProgressBar.callback` is one::

    with ProgressBar("simulate", total=runs, unit="runs") as bar:
        res = simulate(..., progress=bar.callback)
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, TextIO

from tqdm import tqdm

__all__ = ["ProgressBar", "RateProgress", "Throughput", "progress_enabled", "progress_interval",
           "rate_text"]

TTY_DELAY = 1.0  # s before a terminal bar appears
TTY_REFRESH = 0.5  # s between redraws of a terminal bar
LOG_INTERVAL = 5.0  # s between plain lines off a terminal


ETA_FROM = 0.02  # an ETA is shown once this fraction of the work is done ("?" before)


class _Tqdm(tqdm):
    monitor_interval = 0  # no monitor thread: displays are driven by update() alone

    @property
    def format_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = dict(super().format_dict)
        if d.get("total") and d["n"] < ETA_FROM * d["total"]:
            d["rate"] = 0  # the first sliver (a compile, a start-up) would give hours
        return d


class _Lines:
    """A file for tqdm that turns its carriage-return redraws into whole lines."""

    def __init__(self, stream: TextIO):
        self.stream = stream

    def write(self, s: str) -> int:
        text = s.replace("\r", "").rstrip()
        if text:
            self.stream.write(text + "\n")
        return len(s)

    def flush(self) -> None:
        self.stream.flush()


def progress_interval() -> float:
    """Seconds between plain lines off a terminal (``NCS_FSM_PROGRESS_INTERVAL``, default 5)."""
    try:
        v = float(os.environ.get("NCS_FSM_PROGRESS_INTERVAL", LOG_INTERVAL))
    except ValueError:
        return LOG_INTERVAL
    return v if 0.0 <= v < 1e6 else LOG_INTERVAL


def progress_enabled() -> bool:
    return os.environ.get("NCS_FSM_PROGRESS", "1").strip().lower() not in ("0", "no", "off",
                                                                           "false")


class ProgressBar:
    """One phase of work with a known total, in any unit (runs, generations, ...).

    ``update_to(done)`` sets the amount done; ``callback(done, total)`` maps a library callback's
    own units onto this bar (``done / total`` of ``self.total``); ``note(text)`` sets a short
    text shown after the counts. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, label: str, total: float, unit: str = "", *,
                 file: TextIO | None = None, interval: float | None = None,
                 enabled: bool | None = None):
        stream = file if file is not None else sys.stderr
        self.label, self.total, self.unit = label, float(total), unit
        tty = self._tty = bool(getattr(stream, "isatty", lambda: False)())
        on = progress_enabled() if enabled is None else enabled
        counts = "{n:.0f}/{total:.0f}" + (f" {unit}" if unit else "")
        if tty:
            fmt = "{desc}: {percentage:3.0f}%|{bar}| " + counts + \
                " [{elapsed}<{remaining}]{postfix}"
            delay, every, out = TTY_DELAY, TTY_REFRESH, stream
        else:
            fmt = "{desc}: {percentage:3.0f} % (" + counts + \
                "), {elapsed} elapsed, ETA {remaining}{postfix}"
            every = progress_interval() if interval is None else interval
            delay, out = every, _Lines(stream)
        self._bar: Any = _Tqdm(total=self.total, desc=label, file=out, disable=not on,
                               delay=delay, mininterval=every, miniters=0, bar_format=fmt,
                               dynamic_ncols=tty, leave=True, ascii=not tty)

    def update_to(self, done: float) -> None:
        done = min(max(float(done), 0.0), self.total)
        delta = done - self._bar.n
        if delta > 0:
            self._bar.update(delta)

    def set_total(self, total: float) -> None:
        """A new total (the work turned out smaller, e.g. partly cached), before any update."""
        self.total = self._bar.total = float(total)

    def callback(self, done: float, total: float) -> None:
        """A ``progress(done, total)`` callback for library code."""
        self.update_to(self.total * done / total if total else self.total)

    def note(self, text: str) -> None:
        self._bar.set_postfix_str(text, refresh=False)

    def close(self) -> None:
        bar = self._bar
        if not self._tty and getattr(bar, "last_print_n", None) == bar.n and bar.n > 0:
            bar.leave = False  # off a terminal the last state is already a line: not twice
        bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()



class Throughput:
    """Work per second since this object was made, as a short text for :meth:`ProgressBar.note`
    (``add(n)`` counts ``n`` more and returns e.g. ``"120 runs/s"``)."""

    def __init__(self, unit: str = "runs"):
        self.unit, self.count, self.started = unit, 0, time.perf_counter()

    def add(self, n: int) -> str:
        self.count += n
        return self.text()

    def set(self, count: int) -> str:
        self.count = count
        return self.text()

    def text(self) -> str:
        dt = time.perf_counter() - self.started
        return rate_text(self.count / dt if dt > 0 else 0.0, self.unit)


def rate_text(rate: float, unit: str) -> str:
    """``0.0417 points/s``, ``12.5 runs/s``, ``1180 runs/s``: three significant digits."""
    return f"{rate:.3g} {unit}/s" if rate < 100 else f"{rate:.0f} {unit}/s"


class RateProgress:
    """A ``progress(done, total)`` callback for a bar, showing the bar's units per second (e.g.
    ``120 runs/s``) after the counts; with workers, it moves as their parts finish."""

    def __init__(self, bar: ProgressBar):
        self.bar = bar
        self.rate = Throughput(bar.unit or "items")

    def __call__(self, done: float, total: float) -> None:
        self.bar.note(self.rate.set(int(self.bar.total * done / total) if total else 0))
        self.bar.callback(done, total)
