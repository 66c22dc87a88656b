"""Result types of the evaluation harness (one trial; one agent on one scenario)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TrialResult:
    """One trial: an agent run for a fixed time from one ring face with one seed.

    Distances are those of the centre of mass between the first and the last observation:
    ``distance`` along the heading (+x of the world, the paper's rolling direction) and
    ``straight_distance`` the horizontal straight-line displacement. ``com_path`` (n + 1, 3)
    holds the centre of mass at reset and after each of the n control steps. ``diverged``
    marks a trial whose centre of mass moved faster than any rolling robot can (a simulation
    blow-up): its distance means nothing.
    """

    agent: str
    scenario: str
    trial: int
    seed: int
    face: int
    seconds: float
    distance: float
    straight_distance: float
    max_tension: float
    com_path: np.ndarray = field(repr=False)
    diverged: bool = False

    def to_dict(self, with_path: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = {
            "agent": self.agent,
            "scenario": self.scenario,
            "trial": self.trial,
            "seed": self.seed,
            "face": self.face,
            "seconds": self.seconds,
            "distance": self.distance,
            "straight_distance": self.straight_distance,
            "max_tension": self.max_tension,
            "diverged": self.diverged,
        }
        if with_path:
            out["com_path"] = np.asarray(self.com_path).tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialResult:
        path = np.asarray(data.get("com_path", np.zeros((0, 3))), dtype=np.float64)
        fields = {k: v for k, v in data.items() if k != "com_path"}
        return cls(com_path=path.reshape(-1, 3), **fields)


@dataclass(frozen=True)
class EvalResult:
    """All trials of one agent on one scenario, with Table I's summary (mean +- std)."""

    agent: str
    scenario: str
    trials: tuple[TrialResult, ...]

    def _values(self, name: str) -> np.ndarray:
        return np.array([getattr(t, name) for t in self.trials], dtype=np.float64)

    @property
    def distances(self) -> np.ndarray:
        return self._values("distance")

    @property
    def straight_distances(self) -> np.ndarray:
        return self._values("straight_distance")

    @property
    def mean_distance(self) -> float:
        return float(self.distances.mean())

    @property
    def std_distance(self) -> float:
        # population std over the trials, as "mean +- std of 5 trials" is usually reported
        return float(self.distances.std())

    @property
    def max_tension(self) -> float:
        return float(self._values("max_tension").max())

    @property
    def n_diverged(self) -> int:
        return sum(t.diverged for t in self.trials)

    def summary(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "scenario": self.scenario,
            "n_trials": len(self.trials),
            "mean_distance": self.mean_distance,
            "std_distance": self.std_distance,
            "mean_straight_distance": float(self.straight_distances.mean()),
            "max_tension": self.max_tension,
            "n_diverged": self.n_diverged,
        }
