"""The tables of a sweep: ``sweep.csv`` (tidy: one row per point, one column per quantity) and
``sweep.jsonl`` (one JSON object per point, types kept: numbers, lists, nested links); a study
file's ``stem`` replaces ``sweep``."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from typing import Any

from ..analysis.export import json_plain

__all__ = ["flat_row", "write_tables"]


def flat_row(row: dict[str, Any]) -> dict[str, Any]:
    """A point's row with one value per column: ``J_ci95_lo``/``_hi``, ``link.sc.dropped``,
    ``lost_packets`` (their total), ``warnings`` joined by ``; ``."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if k == "J_ci95":
            out["J_ci95_lo"], out["J_ci95_hi"] = v
        elif k == "links":
            for name, st in v.items():
                out.update({f"link.{name}.{f}": x for f, x in st.items()})
        elif k == "lost_packets":
            out[k] = sum(v.values())
        elif k == "warnings":
            out[k] = "; ".join(v)
        else:
            out[k] = v
    return out


def write_tables(out_dir: str, rows: Sequence[dict[str, Any]], stem: str = "sweep") -> list[str]:
    csv_path = os.path.join(out_dir, f"{stem}.csv")
    flat = [flat_row(r) for r in rows]
    fields: list[str] = []
    for r in flat:
        fields += [k for k in r if k not in fields]
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in json_plain(r).items()}
                    for r in flat)
    jl_path = os.path.join(out_dir, f"{stem}.jsonl")
    with open(jl_path, "w", encoding="utf-8") as f:
        for r in rows:
            f.write(json.dumps(json_plain(r), allow_nan=False) + "\n")
    return [csv_path, jl_path]
