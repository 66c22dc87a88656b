"""Table II of the paper (appendix): two sequential 5 s local controllers against one 10 s
local controller, trained by trajectory-centric RL on the full state from one ring face.

Arms (same sample budget per iteration: N chains of 100 steps = 10 s each):

* ``sequential``: two 50-step controllers; every sample runs segment 1 from the face, then
  segment 2 as a new episode from segment 1's exact end state. Segment 2 is sampled from
  the start but trained only once segment 1 has stabilised
  (:class:`~sb3_mdgps.experiments.criteria.Stabilisation`).
* ``single``: one 100-step controller.

Each segment run is one episode (paper, Algorithm 2 line 7), so the sequential arm uses 2N
episodes an iteration and the single arm N; both use N·100 control steps.
Per iteration the mean 10 s distance of the N samples is recorded (and, as an extra
evaluation not counted as episodes, the noise-free 10 s distance of the mean controllers).
Episodes until convergence is the cumulative count at the settling iteration of the sampled
10 s distance curve (:func:`~sb3_mdgps.experiments.criteria.settling_iteration`).

Run ``python -m sb3_mdgps.experiments.table2 --seeds 0 1 2 --out results/table2``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

from sb3_mdgps.experiments.chain import sample_chain
from sb3_mdgps.experiments.criteria import Stabilisation, settling_iteration
from sb3_mdgps.experiments.trajopt import SegmentLearner, TrajOptConfig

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


def make_env(config: Table2Config) -> gym.Env:
    """The SuperBall-v0 environment of the experiment."""
    import envs  # noqa: F401  (registers SuperBall-v0)

    return gym.make("SuperBall-v0", **config.env_kwargs)


def run_arm(
    arm: str,
    seed: int,
    config: Table2Config,
    env: gym.Env | None = None,
    log: Callable[[str], None] | None = None,
) -> ArmResult:
    """Train one arm from ``config.face`` for ``config.n_iterations`` iterations."""
    config.horizons(arm)  # validates the arm name
    own_env = env is None
    env = make_env(config) if env is None else env
    try:
        return _run_arm(arm, seed, config, env, log)
    finally:
        if own_env:
            env.close()


def _run_arm(
    arm: str,
    seed: int,
    config: Table2Config,
    env: gym.Env,
    log: Callable[[str], None] | None,
) -> ArmResult:
    horizons = config.horizons(arm)
    raw = env.unwrapped
    _, info = env.reset(seed=seed, options={"face": config.face})
    start = raw.snapshot()
    dX = np.asarray(info["state"]).size
    dU = env.action_space.shape[0]
    rng = np.random.default_rng(seed)
    learners = [
        SegmentLearner(T, dX, dU, config.trajopt, seed=seed + 1000 * i)
        for i, T in enumerate(horizons)
    ]
    seg_history: list[list[float]] = [[] for _ in horizons]
    records: list[IterationRecord] = []
    episodes = steps = 0
    for it in range(config.n_iterations):
        t0 = time.perf_counter()
        controllers = [lr.controller for lr in learners]
        samples = sample_chain(env, start, controllers, config.n_samples, rng, config.noise_sigma)
        episodes += config.n_samples * len(horizons)
        steps += config.n_samples * sum(horizons)
        # Segment l trains once segment l-1 has stabilised; a decision, once made, stays.
        n_train = 1
        while n_train < len(learners) and (
            learners[n_train].n_updates > 0
            or config.stabilisation(seg_history[n_train - 1], samples[n_train - 1].end_spread)
        ):
            n_train += 1
        kls, mults = [], []
        for i, (lr, s) in enumerate(zip(learners, samples, strict=True)):
            if i < n_train:
                stats = lr.update(s.X, s.U, raw.cost)
                seg_history[i].append(float(s.distance.mean()))
                kls.append(stats.kl)
            else:
                kls.append(float("nan"))
            mults.append(lr.step_mult)
        d10 = samples[-1].end_distance
        evaluation = sample_chain(env, start, controllers, 1, rng, mean_only=True)
        rec = IterationRecord(
            arm=arm,
            seed=seed,
            iteration=it,
            episodes=episodes,
            control_steps=steps,
            distance_10s=float(d10.mean()),
            distance_10s_std=float(d10.std()),
            distance_10s_mean_controller=float(evaluation[-1].end_distance[0]),
            segment_distances=tuple(float(s.distance.mean()) for s in samples),
            end_spread=tuple(s.end_spread for s in samples),
            segments_trained=n_train,
            step_mult=tuple(mults),
            kl=tuple(kls),
            wall_s=time.perf_counter() - t0,
        )
        records.append(rec)
        if log is not None:
            log(
                f"{arm:10s} seed {seed} it {it:3d} episodes {episodes:5d} "
                f"d10 {rec.distance_10s:+.3f}±{rec.distance_10s_std:.3f} "
                f"(mean ctrl {rec.distance_10s_mean_controller:+.3f}) "
                f"segs {', '.join(f'{d:+.2f}' for d in rec.segment_distances)} "
                f"trained {n_train} mult {', '.join(f'{m:.2f}' for m in mults)} "
                f"{rec.wall_s:.1f}s"
            )
    return summarise_arm(records, config)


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


def run_table2(
    seeds: Sequence[int],
    config: Table2Config,
    arms: Sequence[str] = ARMS,
    log: Callable[[str], None] | None = print,
    on_result: Callable[[list[ArmResult]], None] | None = None,
) -> list[ArmResult]:
    """Both arms for every seed (seed by seed, so a cut-short run stays balanced), one
    environment reused throughout; ``on_result`` gets the results so far after each arm."""
    env = make_env(config)
    results: list[ArmResult] = []
    try:
        for seed in seeds:
            for arm in arms:
                results.append(run_arm(arm, seed, config, env, log))
                if on_result is not None:
                    on_result(results)
        return results
    finally:
        env.close()


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m sb3_mdgps.experiments.table2",
        description="Table II: two sequential 5 s local controllers vs one 10 s controller.",
    )
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--out", type=Path, default=Path("results/table2"))
    p.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    p.add_argument("--face", type=int, default=0)
    p.add_argument("--segment-steps", type=int, default=50)
    p.add_argument("--segments", type=int, default=2)
    p.add_argument("--iterations", type=int, default=30)
    p.add_argument("--samples", type=int, default=15)
    p.add_argument("--init-var", type=float, default=TrajOptConfig.init_var)
    p.add_argument("--kl-step", type=float, default=TrajOptConfig.base_kl_step)
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> list[ArmResult]:
    """Command-line entry point: run, print the summary, write table.md/.csv and curve.png."""
    from sb3_mdgps.experiments.report import settle_meta, summary_lines, write_outputs

    args = parse_args(argv)
    config = Table2Config(
        face=args.face,
        segment_steps=args.segment_steps,
        n_segments=args.segments,
        n_iterations=args.iterations,
        n_samples=args.samples,
        trajopt=TrajOptConfig(init_var=args.init_var, base_kl_step=args.kl_step),
    )
    t0 = time.perf_counter()
    command = "python -m sb3_mdgps.experiments.table2 " + " ".join(
        [
            f"--seeds {' '.join(map(str, args.seeds))}",
            f"--out {args.out}",
            f"--arms {' '.join(args.arms)}",
            f"--face {args.face}",
            f"--segment-steps {args.segment_steps}",
            f"--segments {args.segments}",
            f"--iterations {args.iterations}",
            f"--samples {args.samples}",
            f"--init-var {args.init_var}",
            f"--kl-step {args.kl_step}",
        ]
    )

    def save(results: list[ArmResult]) -> None:
        meta = {"command": command, "wall_s": time.perf_counter() - t0, "config": asdict(config)}
        meta.update(settle_meta(config))
        write_outputs(results, args.out, meta)

    # One BLAS thread: the fits are small, and the run is sized for one core.
    with threadpool_limits(limits=1):
        results = run_table2(args.seeds, config, args.arms, on_result=save)
    for line in summary_lines(results):
        print(line)
    return results


if __name__ == "__main__":
    main()
