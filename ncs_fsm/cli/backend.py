"""The execution options of ``simulate`` and ``tune``: ``--workers N`` (local processes),
``--dask-workers N`` (a local Dask cluster) and ``--scheduler tcp://HOST:PORT`` (an existing
one). They exclude each other; all are checked before any work (:func:`backend_of`), and the
executor is opened once per command (:func:`open_backend`) and kept for all its phases."""

from __future__ import annotations

import argparse
from typing import Any

from .common import UsageError, _positive_int

__all__ = ["add_backend_options", "backend_of", "open_backend"]


def add_backend_options(p: argparse.ArgumentParser, workers_help: str) -> None:
    p.add_argument("--workers", type=_positive_int, default=1, help=workers_help)
    p.add_argument("--dask-workers", type=_positive_int, default=None, metavar="N",
                   help="run on a local Dask cluster of N worker processes (needs the extra "
                   "ncs_fsm[dask])")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="run on an existing Dask cluster (started with dask scheduler and dask "
                   "worker); no answer within 10 s is an error ($NCS_FSM_CONNECT_TIMEOUT)")


def backend_of(args: argparse.Namespace) -> dict[str, Any]:
    """The backend keywords of ``args``, checked (UsageError: exit code 2, one line)."""
    from ..analysis.execution import check_backend
    from ..errors import ParameterError

    kw = {"workers": args.workers, "scheduler": args.scheduler,
          "dask_workers": args.dask_workers}
    try:
        check_backend(**kw)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    return kw


def open_backend(kw: dict[str, Any]) -> Any:
    """The executor of checked backend keywords (a context manager)."""
    from ..analysis.execution import open_executor

    return open_executor(**kw)
