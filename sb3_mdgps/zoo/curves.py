"""Learning curves from runs' ``evaluations.npz``, aggregated over seeds, and sample cost.

A curve is the harness distance (mean over the evaluation's trials) against env steps and
against training wall time.  Seeds of one algorithm are averaged on a common step grid by
linear interpolation between evaluations.  The sample cost of reaching a reference (the
hand-engineered gait's distance) is the env steps of the first evaluation at or above it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_mdgps.zoo.callbacks import load_evaluations


@dataclass(frozen=True)
class Curve:
    """One run's evaluations: steps (n,), training seconds (n,), distances (n, trials) in m."""

    label: str
    timesteps: np.ndarray
    walltime: np.ndarray
    distances: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.timesteps)
        if n == 0 or len(self.walltime) != n or self.distances.shape[0] != n:
            raise ValueError(
                f"curve {self.label!r}: need n >= 1 evaluations with matching lengths, got "
                f"{len(self.timesteps)} steps, {len(self.walltime)} times, "
                f"{self.distances.shape[0]} distance rows"
            )
        if np.any(np.diff(self.timesteps) <= 0):
            raise ValueError(f"curve {self.label!r}: timesteps must increase, got {self.timesteps}")

    @property
    def mean(self) -> np.ndarray:
        """Mean distance over the trials of each evaluation (m)."""
        return self.distances.mean(axis=1)

    @classmethod
    def from_run(cls, run_dir: str | Path, label: str | None = None) -> Curve:
        path = Path(run_dir) / "evaluations.npz"
        evals = load_evaluations(path)
        if not evals:
            raise FileNotFoundError(f"{path} does not exist (train with --eval-freq > 0)")
        return cls(
            label or Path(run_dir).name,
            np.asarray(evals["timesteps"], dtype=np.int64),
            np.asarray(evals["walltime"], dtype=np.float64),
            np.atleast_2d(np.asarray(evals["results"], dtype=np.float64)),
        )


def curve_up_to(curve: Curve, steps: int) -> Curve:
    """The evaluations of ``curve`` at no more than ``steps`` env steps: a longer run read as
    the run of that budget it began as (the same run wherever nothing in the algorithm
    depends on the total budget, such as a constant learning rate)."""
    keep = curve.timesteps <= steps
    if not keep.any():
        raise ValueError(f"curve {curve.label!r} has no evaluation at or before {steps} steps")
    return Curve(curve.label, curve.timesteps[keep], curve.walltime[keep], curve.distances[keep])


def steps_to_reach(curve: Curve, threshold: float) -> int | None:
    """Env steps of the first evaluation whose mean distance is >= ``threshold`` (None if
    no evaluation gets there)."""
    hits = np.flatnonzero(curve.mean >= threshold)
    return int(curve.timesteps[hits[0]]) if hits.size else None


def seconds_to_reach(curve: Curve, threshold: float) -> float | None:
    """Training seconds of the first evaluation at or above ``threshold`` (None if never)."""
    hits = np.flatnonzero(curve.mean >= threshold)
    return float(curve.walltime[hits[0]]) if hits.size else None


def median_or_none(values: Sequence[float | None]) -> float | None:
    """Median over seeds, counting a seed that never got there as infinitely late: None when
    at least half the seeds never got there."""
    if not values:
        return None
    arr = np.array([np.inf if v is None else v for v in values], dtype=np.float64)
    med = float(np.median(arr))
    return med if np.isfinite(med) else None


def on_grid(curves: Sequence[Curve], grid: np.ndarray, x: str = "timesteps") -> np.ndarray:
    """Each curve's mean distance interpolated at ``grid`` (NaN outside its range): (runs,
    len(grid)).  ``x``: ``"timesteps"`` or ``"walltime"``."""
    out = np.full((len(curves), len(grid)), np.nan)
    for i, c in enumerate(curves):
        xs = getattr(c, x).astype(np.float64)
        inside = (grid >= xs[0]) & (grid <= xs[-1])
        out[i, inside] = np.interp(grid[inside], xs, c.mean)
    return out


@dataclass(frozen=True)
class AlgoSummary:
    """An algorithm's seeds: curves, final distances and the cost of reaching a reference."""

    algo: str
    curves: tuple[Curve, ...]
    reference: float | None

    @property
    def final(self) -> np.ndarray:
        return np.array([c.mean[-1] for c in self.curves])

    @property
    def best(self) -> np.ndarray:
        return np.array([c.mean.max() for c in self.curves])

    @property
    def steps(self) -> np.ndarray:
        return np.array([c.timesteps[-1] for c in self.curves])

    @property
    def train_seconds(self) -> np.ndarray:
        return np.array([c.walltime[-1] for c in self.curves])

    def reach_steps(self) -> list[int | None]:
        if self.reference is None:
            return [None] * len(self.curves)
        return [steps_to_reach(c, self.reference) for c in self.curves]

    def reach_seconds(self) -> list[float | None]:
        if self.reference is None:
            return [None] * len(self.curves)
        return [seconds_to_reach(c, self.reference) for c in self.curves]

    def to_dict(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "seeds": len(self.curves),
            "env_steps": self.steps.tolist(),
            "train_seconds": self.train_seconds.tolist(),
            "final_distance": self.final.tolist(),
            "best_distance": self.best.tolist(),
            "reference_distance": self.reference,
            "steps_to_reference": self.reach_steps(),
            "median_steps_to_reference": median_or_none(self.reach_steps()),
            "seconds_to_reference": self.reach_seconds(),
            "curves": [
                {
                    "run": c.label,
                    "timesteps": c.timesteps.tolist(),
                    "walltime": c.walltime.tolist(),
                    "mean_distance": c.mean.tolist(),
                }
                for c in self.curves
            ],
        }


def _fmt(values: np.ndarray, unit: str = "", digits: int = 2) -> str:
    if values.size == 1:
        return f"{values[0]:.{digits}f}{unit}"
    return f"{values.mean():.{digits}f} ± {values.std():.{digits}f}{unit}"


def markdown_table(summaries: Sequence[AlgoSummary], seconds: float) -> str:
    """Summary table: distance at the end and at best, and the cost of the reference."""
    ref = next((s.reference for s in summaries if s.reference is not None), None)
    ref_txt = "n/a" if ref is None else f"{ref:.2f} m"
    lines = [
        f"| algo | seeds | env steps | train time (s, median) | final distance in {seconds:g} s "
        f"(m) | best (m) | env steps to gait ({ref_txt}), median | train s to gait, median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        reach = s.reach_steps()
        n_hit = sum(r is not None for r in reach)
        med = median_or_none(reach)
        med_txt = "not reached" if med is None else f"{med:,.0f}"
        secs = median_or_none(s.reach_seconds())
        secs_txt = "-" if secs is None else f"{secs:.0f}"
        lines.append(
            f"| {s.algo} | {len(s.curves)} | {int(np.median(s.steps)):,} "
            f"| {np.median(s.train_seconds):.0f} | {_fmt(s.final)} | {_fmt(s.best)} "
            f"| {med_txt} ({n_hit}/{len(reach)} seeds) | {secs_txt} |"
        )
    return "\n".join(lines) + "\n"


def markdown_curve_table(summaries: Sequence[AlgoSummary], grid: np.ndarray) -> str:
    """Mean ± std over seeds of the distance at each step of ``grid``, one column per algo."""
    head = "| env steps | " + " | ".join(s.algo for s in summaries) + " |"
    lines = [head, "|---|" + "---|" * len(summaries)]
    values = [on_grid(s.curves, grid) for s in summaries]
    for j, step in enumerate(grid):
        cells = []
        for v in values:
            col = v[:, j][np.isfinite(v[:, j])]
            cells.append("-" if col.size == 0 else _fmt(col))
        lines.append(f"| {int(step):,} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
