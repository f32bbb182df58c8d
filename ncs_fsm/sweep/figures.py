"""Figures of a sweep: lines with 95 % bands over one parameter, a heatmap over two.

The stability boundary is where runs start (or stop) diverging: on the lines, the points with
diverging runs are marked and a dashed line stands between every two neighbouring points of
which one has diverging runs and the other none; on the heatmap, cells with diverging runs are
hatched grey (their E[J] is not coloured, it would swamp the scale) and the boundary of that
region is drawn in red.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..analysis.plots import _figure, save
from .grid import Axis

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["fig_heatmap", "fig_lines", "fig_ratio", "sweep_figures"]


def _positions(axis: Axis) -> tuple[np.ndarray, list[str]]:
    """Numeric axes at their values, others (``delay_law``) at 0, 1, 2, ..."""
    if all(isinstance(v, int | float) for v in axis.values):
        return np.array(axis.values, dtype=float), [f"{v:g}" for v in axis.values]
    return np.arange(len(axis.values), dtype=float), [str(v) for v in axis.values]


def _j(rows: Sequence[dict[str, Any]], key: str = "J_mean") -> np.ndarray:
    return np.array([np.nan if r[key] is None else float(r[key]) for r in rows])


def fig_lines(axis: Axis, rows: Sequence[dict[str, Any]], title: str = "") -> Figure:
    x, labels = _positions(axis)
    j = _j(rows)
    lo = np.array([np.nan if r["J_ci95"][0] is None else r["J_ci95"][0] for r in rows], float)
    hi = np.array([np.nan if r["J_ci95"][1] is None else r["J_ci95"][1] for r in rows], float)
    bad = np.array([bool(r["unstable"]) for r in rows])
    fig = _figure(figsize=(6.5, 4))
    ax = fig.subplots()
    ok = ~bad
    ax.fill_between(x, np.where(ok, lo, np.nan), np.where(ok, hi, np.nan), alpha=0.3,
                    label="95 % interval of E[J]")
    ax.plot(x[ok], j[ok], "o-", label="E[J]")
    if bad.any():
        ax.plot(x[bad], np.full(bad.sum(), np.nanmax(j[ok]) if ok.any() else 1.0), "rx",
                ms=9, label="runs diverge (E[J] not shown)")
        for n, k in enumerate(np.flatnonzero(bad[1:] != bad[:-1])):  # each change of status
            ax.axvline(0.5 * (x[k] + x[k + 1]), color="r", ls="--",
                       label="_nolegend_" if n else "stability boundary")
    ax.set_xticks(x, labels) if len(x) <= 12 else None
    ax.set_xlabel(axis.name)
    ax.set_ylabel("E[J]")
    ax.legend(fontsize=8)
    ax.set_title(title or f"E[J] over {axis.name}")
    return fig


def fig_heatmap(ax1: Axis, ax2: Axis, rows: Sequence[dict[str, Any]],
                title: str = "") -> Figure:
    """``rows`` in grid order (``ax2`` varying fastest): ax1 on x, ax2 on y."""
    n1, n2 = len(ax1.values), len(ax2.values)
    j = _j(rows).reshape(n1, n2).T
    bad = np.array([bool(r["unstable"]) for r in rows]).reshape(n1, n2).T
    fig = _figure(figsize=(6.5, 5))
    ax = fig.subplots()
    shown = np.ma.masked_where(bad | ~np.isfinite(j), j)
    norm = None
    if shown.count() and shown.min() > 0 and shown.max() > 100 * shown.min():
        from matplotlib.colors import LogNorm

        norm = LogNorm(vmin=float(shown.min()), vmax=float(shown.max()))
    mesh = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis", norm=norm,
                     extent=(-0.5, n1 - 0.5, -0.5, n2 - 0.5))
    fig.colorbar(mesh, ax=ax, label="E[J] (points without diverging runs)"
                 + (", log scale" if norm is not None else ""))
    for i1 in range(n1):
        for i2 in range(n2):
            if bad[i2, i1]:
                ax.add_patch(_hatched(i1, i2))
    for (xa, xb), (ya, yb) in _boundary(bad):
        ax.plot([xa, xb], [ya, yb], "r-", lw=2.5)
    if bad.any():
        ax.plot([], [], "s", color="0.6", label="runs diverge")
        if not bad.all():
            ax.plot([], [], "r-", label="stability boundary")
        ax.legend(fontsize=8, loc="upper right")
    else:
        ax.text(0.99, 0.01, "no diverging runs", transform=ax.transAxes, ha="right",
                va="bottom", fontsize=8, color="w")
    _grid_labels(ax, ax1, ax2, title or f"E[J] over {ax1.name} x {ax2.name}")
    return fig


def fig_ratio(ax1: Axis, ax2: Axis, rows: Sequence[dict[str, Any]],
              base: Sequence[dict[str, Any]], title: str = "") -> Figure:
    """E[J] of ``rows`` over E[J] of ``base`` (two sweeps of the same grid, in grid order) per
    cell, written in it: below 1 (blue) ``rows`` cost less. Cells where either has diverging
    runs are hatched grey."""
    from matplotlib.colors import TwoSlopeNorm

    n1, n2 = len(ax1.values), len(ax2.values)
    ratio = (_j(rows) / _j(base)).reshape(n1, n2).T
    bad = np.array([bool(r["unstable"] or b["unstable"]) for r, b in zip(rows, base,
                                                                       strict=True)])
    bad = bad.reshape(n1, n2).T
    shown = np.ma.masked_where(bad | ~np.isfinite(ratio), ratio)
    fig = _figure(figsize=(6.5, 5))
    ax = fig.subplots()
    lo = float(min(shown.min(), 0.99)) if shown.count() else 0.5
    hi = float(max(shown.max(), 1.01)) if shown.count() else 2.0
    norm = TwoSlopeNorm(1.0, lo, hi)
    mesh = ax.imshow(shown, origin="lower", aspect="auto", cmap="RdBu_r", norm=norm,
                     extent=(-0.5, n1 - 0.5, -0.5, n2 - 0.5))
    fig.colorbar(mesh, ax=ax, label="ratio of E[J] (below 1: lower cost)")
    for i1 in range(n1):
        for i2 in range(n2):
            if bad[i2, i1]:
                ax.add_patch(_hatched(i1, i2))
            elif np.isfinite(ratio[i2, i1]):
                dark = abs(float(norm(ratio[i2, i1])) - 0.5) > 0.3
                ax.text(i1, i2, f"{ratio[i2, i1]:.2f}", ha="center", va="center", fontsize=7,
                        color="w" if dark else "k")
    _grid_labels(ax, ax1, ax2, title or f"ratio of E[J] over {ax1.name} x {ax2.name}")
    return fig


def _grid_labels(ax: Any, ax1: Axis, ax2: Axis, title: str) -> None:
    """Ticks at the cells of a heatmap over ``ax1`` (x) x ``ax2`` (y), axis names, title."""
    ax.set_xticks(range(len(ax1.values)), _positions(ax1)[1])
    ax.set_yticks(range(len(ax2.values)), _positions(ax2)[1])
    ax.set_xlabel(ax1.name)
    ax.set_ylabel(ax2.name)
    ax.set_title(title)


def _boundary(bad: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The cell edges between points with and without diverging runs (``bad[y, x]``)."""
    out = []
    ny, nx = bad.shape
    for y in range(ny):
        for x in range(nx):
            if x + 1 < nx and bad[y, x] != bad[y, x + 1]:
                out.append(((x + 0.5, x + 0.5), (y - 0.5, y + 0.5)))
            if y + 1 < ny and bad[y, x] != bad[y + 1, x]:
                out.append(((x - 0.5, x + 0.5), (y + 0.5, y + 0.5)))
    return out


def _hatched(i1: int, i2: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((i1 - 0.5, i2 - 0.5), 1, 1, facecolor="0.6", hatch="xx", edgecolor="0.3",
                     linewidth=0)


def sweep_figures(out_dir: str, axes: Sequence[Axis], rows: Sequence[dict[str, Any]],
                  title: str = "", stem: str = "sweep") -> list[str]:
    """``sweep_lines.png`` for one axis, ``sweep_heatmap.png`` for two; none for more."""
    if len(axes) == 1:
        return [save(fig_lines(axes[0], rows, title),
                     os.path.join(out_dir, f"{stem}_lines.png"))]
    if len(axes) == 2:
        return [save(fig_heatmap(axes[0], axes[1], rows, title),
                     os.path.join(out_dir, f"{stem}_heatmap.png"))]
    return []
