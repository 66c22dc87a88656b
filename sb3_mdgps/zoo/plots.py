"""Learning-curve figures: distance against env steps and against training wall time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from sb3_mdgps.zoo.curves import AlgoSummary, on_grid  # noqa: E402


def _band(ax: plt.Axes, summary: AlgoSummary, x: str, color: str) -> None:
    # mean +- std over the range every seed covers; each seed's own line goes beyond it
    lo = max(float(getattr(c, x)[0]) for c in summary.curves)
    hi = min(float(getattr(c, x)[-1]) for c in summary.curves)
    grid = np.linspace(lo, max(lo, hi), 200)
    values = on_grid(summary.curves, grid, x)
    mean, std = values.mean(axis=0), values.std(axis=0)
    ax.plot(grid, mean, color=color, label=f"{summary.algo} ({len(summary.curves)} seeds)")
    ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
    for c in summary.curves:
        ax.plot(getattr(c, x), c.mean, color=color, alpha=0.35, lw=0.8, marker=".", ms=3)


def plot_learning_curves(
    summaries: Sequence[AlgoSummary], path: str | Path, seconds: float, title: str = ""
) -> Path:
    """Two panels (env steps, wall time): mean ± std over seeds, thin lines per seed, and the
    hand-engineered gait's distance as a dashed line."""
    if not summaries:
        raise ValueError("no runs to plot")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, s in enumerate(summaries):
        for ax, x in zip(axes, ("timesteps", "walltime"), strict=True):
            _band(ax, s, x, colors[i % len(colors)])
    ref = next((s.reference for s in summaries if s.reference is not None), None)
    for ax in axes:
        if ref is not None:
            ax.axhline(ref, color="k", ls="--", lw=1, label="hand-engineered gait")
        ax.grid(True, alpha=0.3)
    # "150k", not "150000": six-digit step counts run into each other on the axis
    axes[0].xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v / 1000:g}k" if v else "0"))
    axes[0].set_xlabel("env steps (0.1 s each)")
    axes[1].set_xlabel("training wall time (s, evaluations excluded)")
    axes[0].set_ylabel(f"distance in {seconds:g} s (m)")
    axes[0].legend(fontsize="small")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
