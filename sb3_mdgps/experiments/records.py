"""What the Table II experiment is set to and what it records: its settings, one record per
iteration, and each arm's learning curve with its convergence summary.

The experiment (:mod:`sb3_mdgps.experiments.table2`) and its report
(:mod:`sb3_mdgps.experiments.report`) both build on this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from sb3_mdgps.experiments.criteria import Stabilisation, settling_iteration
from sb3_mdgps.experiments.trajopt import TrajOptConfig

#: The two arms: L segments of T/L steps chained, or one segment of T steps.
ARMS = ("sequential", "single")
#: The paper's Table II (NTRT): episodes until convergence (upper bound) and 10 s distance (m).
PAPER_TABLE2: dict[str, tuple[int, float]] = {"sequential": (700, 3.156), "single": (800, 1.228)}


@dataclass(frozen=True)
class Table2Config:
    """Settings of the experiment.

    Attributes:
        face: ring face (0..5) every sample starts from.
        segment_steps: steps of one sequential segment (paper: 50 steps = 5 s).
        n_segments: segments of the sequential arm (paper: L = 2); the single arm's horizon
            is segment_steps · n_segments.
        n_iterations: iterations per arm and seed.
        n_samples: chains sampled per iteration (the paper's code: 15).
        noise_sigma: time smoothing of the exploration noise (steps).
        trajopt: hyper-parameters of the controller updates.
        stabilisation: when segment l starts training, from segment l-1's history.
        settle_tail, settle_rel_tol, settle_abs_tol: the convergence criterion
            (:func:`settling_iteration` on the sampled 10 s distance curve): the final level
            is the mean of the last ``settle_tail`` iterations, and the curve must have
            stayed in the band for at least that many. (A tail of 3 flagged curves that
            were still rising in the committed run as settled; 5 does not.)
        env_kwargs: keyword arguments of ``gym.make("SuperBall-v0", ...)``.
    """

    face: int = 0
    segment_steps: int = 50
    n_segments: int = 2
    n_iterations: int = 30
    n_samples: int = 15
    noise_sigma: float = 2.0
    trajopt: TrajOptConfig = field(default_factory=TrajOptConfig)
    stabilisation: Stabilisation = field(default_factory=Stabilisation)
    settle_tail: int = 5
    settle_rel_tol: float = 0.15
    settle_abs_tol: float = 0.15
    env_kwargs: dict[str, object] = field(default_factory=lambda: {"observation_mode": "state"})

    def __post_init__(self) -> None:
        if not (isinstance(self.face, int) and 0 <= self.face < 6):
            raise ValueError(f"face must be an int in 0..5, got {self.face!r}")
        for name in ("segment_steps", "n_segments", "n_iterations", "n_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        if self.n_iterations < self.settle_tail:
            raise ValueError(
                f"n_iterations={self.n_iterations} must be >= settle_tail={self.settle_tail}"
            )

    def horizons(self, arm: str) -> tuple[int, ...]:
        """Segment horizons (steps) of ``arm``."""
        if arm == "sequential":
            return (self.segment_steps,) * self.n_segments
        if arm == "single":
            return (self.segment_steps * self.n_segments,)
        raise ValueError(f"unknown arm {arm!r}; valid arms: {', '.join(ARMS)}")


@dataclass(frozen=True)
class IterationRecord:
    """One iteration of one arm and seed; distances in m along the heading."""

    arm: str
    seed: int
    iteration: int
    episodes: int  # cumulative, including this iteration's samples
    control_steps: int  # cumulative
    distance_10s: float  # mean over this iteration's samples
    distance_10s_std: float
    distance_10s_mean_controller: float  # noise-free run of the same controllers, not counted
    segment_distances: tuple[float, ...]  # mean distance rolled in each segment
    end_spread: tuple[float, ...]  # per segment, see SegmentSamples.end_spread
    segments_trained: int  # segments updated this iteration
    step_mult: tuple[float, ...]
    kl: tuple[float, ...]  # achieved total KL of each segment's update (nan: not trained)
    wall_s: float


@dataclass(frozen=True)
class ArmResult:
    """The learning curve of one arm and seed, with its convergence summary."""

    arm: str
    seed: int
    records: tuple[IterationRecord, ...]
    settled_iteration: int | None
    episodes_to_convergence: int | None  # None: did not settle within the run
    final_distance: float  # sampled 10 s distance of the last iteration
    final_distance_mean_controller: float


def summarise_arm(records: Sequence[IterationRecord], config: Table2Config) -> ArmResult:
    """Convergence and final distances of one arm's learning curve (one arm and seed)."""
    if not records or len({(r.arm, r.seed) for r in records}) != 1:
        raise ValueError("records must be a non-empty curve of a single arm and seed")
    curve = [r.distance_10s for r in records]
    k = settling_iteration(curve, config.settle_tail, config.settle_rel_tol, config.settle_abs_tol)
    return ArmResult(
        arm=records[0].arm,
        seed=records[0].seed,
        records=tuple(records),
        settled_iteration=k,
        episodes_to_convergence=None if k is None else records[k].episodes,
        final_distance=records[-1].distance_10s,
        final_distance_mean_controller=records[-1].distance_10s_mean_controller,
    )
