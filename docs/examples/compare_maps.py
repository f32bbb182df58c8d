"""The ratio of two studies' E[J] over the same grid, cell by cell (docs/studies.md).

    python docs/examples/compare_maps.py BASE.yaml OTHER.yaml OUT.png [TITLE]

reads the ``STEM.jsonl`` each study wrote in its ``out`` directory (run them first with
``ncs-fsm sweep --study``) and draws E[J] of OTHER over E[J] of BASE (below 1: OTHER costs less).
"""

from __future__ import annotations

import json
import os
import sys

from ncs_fsm.analysis.plots import save
from ncs_fsm.sweep.figures import fig_ratio
from ncs_fsm.sweep.study import load_study


def rows_of(path: str) -> tuple[object, list[dict[str, object]]]:
    st = load_study(path)
    assert st.out is not None, f"{path}: the study has no out directory"
    with open(os.path.join(st.out, f"{st.stem or 'sweep'}.jsonl"), encoding="utf-8") as f:
        return st, [json.loads(line) for line in f]


def main() -> None:
    base_file, other_file, out = sys.argv[1:4]
    base, base_rows = rows_of(base_file)
    other, other_rows = rows_of(other_file)
    assert base.axes == other.axes, "the two studies sweep different grids"  # type: ignore
    a1, a2 = other.axes  # type: ignore[attr-defined]
    title = sys.argv[4] if len(sys.argv) > 4 else \
        f"{other.name}\nover {base.name}"  # type: ignore[attr-defined]
    print(save(fig_ratio(a1, a2, other_rows, base_rows, title), out))


if __name__ == "__main__":
    main()
