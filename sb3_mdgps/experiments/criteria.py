"""The two stopping rules of the Table II ablation, stated once.

* When a segment has *stabilised* (online, decides when the next segment starts training;
  the paper trains p^{j-1} "until it stabilizes" so that x_0^j has low variance, Section IV).
* When a learning curve has *converged* (offline, for "episodes until convergence",
  Table II): a settling time, the first iteration after which the curve stays in a band
  around its final level.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _check_tolerances(window: int, rel_tol: float, abs_tol: float) -> None:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 2:
        raise ValueError(f"window must be an int >= 2, got {window!r}")
    if not rel_tol >= 0 or not abs_tol >= 0:
        raise ValueError(f"rel_tol and abs_tol must be >= 0, got {rel_tol!r}, {abs_tol!r}")


@dataclass(frozen=True)
class Stabilisation:
    """A segment has stabilised once it has had at least ``min_updates`` updates (the paper
    trains p^1 "for several iterations" first), its last ``window`` iterations' mean sampled
    distances (m) lie within a band of width max(rel_tol · |latest|, abs_tol) and its end states'
    spread (the largest per-axis standard deviation of the centre of mass over the samples,
    m) is at most ``max_end_spread``; after ``max_wait`` updates it counts as stabilised
    regardless, so a chain always trains all its segments.
    """

    window: int = 3
    rel_tol: float = 0.15
    abs_tol: float = 0.05
    max_end_spread: float = 0.1
    min_updates: int = 5
    max_wait: int = 10

    def __post_init__(self) -> None:
        _check_tolerances(self.window, self.rel_tol, self.abs_tol)
        if not self.max_end_spread > 0:
            raise ValueError(f"max_end_spread must be > 0, got {self.max_end_spread!r}")
        low = max(self.window, self.min_updates)
        if self.max_wait < low:
            raise ValueError(
                f"max_wait must be >= max(window, min_updates)={low}, got {self.max_wait!r}"
            )

    def __call__(self, distances: Sequence[float], end_spread: float) -> bool:
        """Whether a segment with these per-iteration mean distances (one per update so
        far, oldest first) and latest end-state spread has stabilised."""
        d = np.asarray(distances, dtype=np.float64)
        if d.size >= self.max_wait:
            return True
        if d.size < max(self.window, self.min_updates):
            return False
        recent = d[-self.window :]
        band = max(self.rel_tol * abs(recent[-1]), self.abs_tol)
        return bool(np.ptp(recent) <= band and end_spread <= self.max_end_spread)


def settling_iteration(
    curve: Sequence[float], tail: int = 3, rel_tol: float = 0.15, abs_tol: float = 0.15
) -> int | None:
    """First index k from which every curve[j], j >= k, is within max(rel_tol·|f|, abs_tol)
    of the final level f = mean(curve[-tail:]).

    Returns None when the curve has not settled for at least ``tail`` points (k would fall
    inside the last ``tail`` entries, so convergence is not observed within the run).
    """
    _check_tolerances(tail, rel_tol, abs_tol)
    c = np.asarray(curve, dtype=np.float64)
    if c.ndim != 1 or c.size < tail:
        raise ValueError(f"curve must be 1-D with at least tail={tail} points, got {c.shape}")
    final = float(c[-tail:].mean())
    band = max(rel_tol * abs(final), abs_tol)
    outside = np.flatnonzero(np.abs(c - final) > band)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return k if k <= c.size - tail else None
