"""Figures in the paper's style, written as PNG files with matplotlib (no screen needed)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..blocks.probe import PacketTrace
from .export import packet_table


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def step_response(path: str, t: np.ndarray, r: np.ndarray, y: np.ndarray, u: np.ndarray,
                  title: str = "") -> str:
    """Paper Fig. 10: step response and control signal."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    a1.plot(t, r, "k--", lw=1, label="reference r")
    a1.plot(t, y, "b", lw=1.4, label="plant output y")
    a1.set_ylabel("y")
    a1.grid(alpha=0.3)
    a1.legend(loc="lower right")
    a2.plot(t, u, "r", lw=1.2, label="controller output u")
    a2.set_ylabel("u")
    a2.set_xlabel("time (s)")
    a2.grid(alpha=0.3)
    a2.legend(loc="upper right")
    if title:
        a1.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def packet_delays(path: str, traces: dict[str, PacketTrace]) -> str:
    """Paper Fig. 12: per-packet delay as stems, dropped packets as red circles."""
    plt = _plt()
    names = list(traces)
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.6 * len(names) + 0.5), squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        tab = packet_table(name, traces[name])
        seq = tab["seq"]
        delay = tab.get("delay", np.full(seq.size, np.nan))
        ok = np.isfinite(delay)
        if ok.any():
            ax.stem(seq[ok], delay[ok], linefmt="b-", markerfmt="b.", basefmt="k-")
        drop = tab["dropped"] == 1
        ax.plot(seq[drop], np.zeros(int(drop.sum())), "o", mfc="none", mec="r",
                label=f"dropped ({int(drop.sum())})")
        if "discarded" in tab:
            disc = tab["discarded"] == 1
            ax.plot(seq[disc], delay[disc], "x", color="orange",
                    label=f"discarded out of order ({int(disc.sum())})")
        ax.set_ylabel("delay (s)")
        ax.set_title(f"link {name}")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("packet number")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def cost_distribution(path: str, J: np.ndarray, reference: float | None = None) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    finite = J[np.isfinite(J)]
    ax.hist(finite, bins=min(60, max(10, finite.size // 20)), color="steelblue", alpha=0.85)
    ax.axvline(float(np.mean(finite)), color="k", lw=1.5, label=f"mean {np.mean(finite):.4f}")
    if reference is not None:
        ax.axvline(reference, color="r", ls="--", lw=1.2, label=f"paper J_min {reference}")
    ax.set_xlabel("J = ITAE + ISCO")
    ax.set_ylabel("realisations")
    ax.set_title(f"distribution of J over {finite.size} realisations")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def all_figures(out_dir: str, t: np.ndarray, signals: dict[str, np.ndarray],
                traces: dict[str, PacketTrace], J: np.ndarray,
                reference: float | None = None, title: str = "") -> list[str]:
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    if all(k in signals for k in ("r", "y", "u")) and signals["y"].shape[0]:
        paths.append(step_response(os.path.join(out_dir, "step_response.png"), t,
                                   signals["r"][0], signals["y"][0], signals["u"][0], title))
    if traces:
        paths.append(packet_delays(os.path.join(out_dir, "packet_delays.png"), traces))
    if J.size > 1:
        paths.append(cost_distribution(os.path.join(out_dir, "cost_distribution.png"), J,
                                       reference))
    return paths


def convergence(path: str, best: np.ndarray, mean: np.ndarray, title: str = "") -> str:
    """Best and mean E[J] (search seeds) per generation."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    gens = np.arange(best.size)
    ax.plot(gens, best, "b-o", ms=3, label="best candidate")
    finite = np.isfinite(mean)
    ax.plot(gens[finite], mean[finite], "g--", label="population mean (stable candidates)")
    ax.set_xlabel("generation")
    ax.set_ylabel("mean J on the search seeds")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title or "convergence")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def landscape(path: str, kp: np.ndarray, ki: np.ndarray, j: np.ndarray,
              best: tuple[float, float], paper: tuple[float, float] | None,
              title: str = "") -> str:
    """E[J] over a Kp-Ki grid (log colour scale), with the optimum and the paper's gains."""
    plt = _plt()
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(6.5, 5))
    jj = np.where(np.isfinite(j), j, np.nan)
    vmax = float(np.nanpercentile(jj, 90))
    vmin = float(np.nanmin(jj))
    mesh = ax.pcolormesh(kp, ki, np.minimum(jj, vmax), shading="auto", cmap="viridis",
                         norm=LogNorm(vmin=vmin, vmax=max(vmax, vmin * 1.01)))
    fig.colorbar(mesh, ax=ax, label="E[J] (clipped at the 90th percentile)")
    levels = vmin * np.array([1.05, 1.2, 1.5, 2.0, 3.0])
    ax.contour(kp, ki, jj, levels=levels[levels < vmax], colors="w", linewidths=0.6)
    ax.plot(*best, "r*", ms=14, label=f"optimum ({best[0]:.4f}, {best[1]:.4f})")
    if paper is not None:
        ax.plot(*paper, "wo", mfc="none", ms=10, mew=2,
                label=f"paper ({paper[0]}, {paper[1]})")
    ax.set_xlabel("Kp")
    ax.set_ylabel("Ki")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "E[J] landscape")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
