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
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

from sb3_mdgps.experiments.chain import sample_chain
from sb3_mdgps.experiments.records import (
    ARMS,
    PAPER_TABLE2,
    ArmResult,
    IterationRecord,
    Table2Config,
    summarise_arm,
)
from sb3_mdgps.experiments.trajopt import SegmentLearner, TrajOptConfig
from sb3_mdgps.local import LinearGaussianPolicy

__all__ = [
    "ARMS",
    "PAPER_TABLE2",
    "ArmResult",
    "IterationRecord",
    "Table2Config",
    "make_env",
    "run_arm",
    "run_table2",
    "save_controllers",
    "summarise_arm",
    "main",
]


def make_env(config: Table2Config) -> gym.Env:
    """The SuperBall-v0 environment of the experiment."""
    import envs  # noqa: F401  (registers SuperBall-v0)

    return gym.make("SuperBall-v0", **config.env_kwargs)


def save_controllers(path: Path, controllers: Sequence[LinearGaussianPolicy], face: int) -> Path:
    """Save a chain's controllers as an MDGPS model of the one condition ``face``, so an MDGPS
    run on that face starts from them (``-params init_controllers:<path>``), as the paper's
    code loaded controllers pretrained by trajectory optimisation alone (its LQR-only runs)
    for some of its segments.  Only the controllers are meant to be read back; the model's
    network is untrained."""
    from sb3_mdgps.mdgps import MDGPS

    env = gym.make("SuperBall-v0", observation_mode="state", initial_faces=[face])
    try:
        model = MDGPS("MlpPolicy", env, n_segments=len(controllers),
                      segment_steps=controllers[0].T, init_controllers=[list(controllers)])
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        model.save(path)
    finally:
        env.close()
    return path.with_suffix(".zip")


def run_arm(
    arm: str,
    seed: int,
    config: Table2Config,
    env: gym.Env | None = None,
    log: Callable[[str], None] | None = None,
    save_to: Path | None = None,
) -> ArmResult:
    """Train one arm from ``config.face`` for ``config.n_iterations`` iterations; with
    ``save_to``, save its final controllers there as ``<arm>_seed_<seed>.zip``
    (:func:`save_controllers`)."""
    config.horizons(arm)  # validates the arm name
    own_env = env is None
    env = make_env(config) if env is None else env
    try:
        return _run_arm(arm, seed, config, env, log, save_to)
    finally:
        if own_env:
            env.close()


def _run_arm(
    arm: str,
    seed: int,
    config: Table2Config,
    env: gym.Env,
    log: Callable[[str], None] | None,
    save_to: Path | None = None,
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
    if save_to is not None:
        save_controllers(Path(save_to) / f"{arm}_seed_{seed}",
                         [lr.controller for lr in learners], config.face)
    return summarise_arm(records, config)


def run_table2(
    seeds: Sequence[int],
    config: Table2Config,
    arms: Sequence[str] = ARMS,
    log: Callable[[str], None] | None = print,
    on_result: Callable[[list[ArmResult]], None] | None = None,
    save_to: Path | None = None,
) -> list[ArmResult]:
    """Both arms for every seed (seed by seed, so a cut-short run stays balanced), one
    environment reused throughout; ``on_result`` gets the results so far after each arm."""
    env = make_env(config)
    results: list[ArmResult] = []
    try:
        for seed in seeds:
            for arm in arms:
                results.append(run_arm(arm, seed, config, env, log, save_to))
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
    p.add_argument("--save-controllers", type=Path, default=None, metavar="DIR",
                   help="save each arm's final controllers as DIR/<arm>_seed_<seed>.zip, an "
                        "MDGPS model an MDGPS run can start from (init_controllers)")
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
        + ([f"--save-controllers {args.save_controllers}"] if args.save_controllers else [])
    )

    def save(results: list[ArmResult]) -> None:
        meta = {"command": command, "wall_s": time.perf_counter() - t0, "config": asdict(config)}
        meta.update(settle_meta(config))
        write_outputs(results, args.out, meta)

    # One BLAS thread: the fits are small, and the run is sized for one core.
    with threadpool_limits(limits=1):
        results = run_table2(args.seeds, config, args.arms, on_result=save,
                             save_to=args.save_controllers)
    for line in summary_lines(results):
        print(line)
    return results


if __name__ == "__main__":
    main()
