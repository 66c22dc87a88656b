"""MDGPS on the six SUPERball faces: the step multiplier's floor decides whether it rolls.

Short runs of MDGPS on SuperBall-v0 (paper, Algorithm 2): all six faces, one segment of
T = 50 steps (``--segments 2``: the paper's two, the second from iteration 5), 15 samples,
on-policy from iteration 1, 2000 S-step minibatches an iteration, the dynamics prior
clustered in 16 principal components; everything else the defaults.  One run per value of
``min_step_mult``.  Records per iteration the samples' mean distance at the end of the last
active segment (5 s a segment) per face, the mean step multiplier, the wall time, and the
global policy's distance in 60 s from each face (deterministic actions).  Writes
benchmarks/results/mdgps_step_floor.json (``--out``).

    python benchmarks/mdgps_step_floor.py [--iterations 6] [--floors 0.1 1] [--segments 1]
        [--out benchmarks/results/mdgps_step_floor.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402, F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "mdgps_step_floor.json"
#: Control steps of the 60 s evaluation (10 Hz).
EVAL_STEPS = 600


def rolled_60s(model: MDGPS, face: int) -> float:
    """Distance along +x of the global policy's deterministic actions in 60 s from ``face``."""
    env = gym.make("SuperBall-v0", max_episode_steps=EVAL_STEPS)
    obs, info = env.reset(seed=face, options={"condition": face})
    for _ in range(EVAL_STEPS):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return float(info["distance"])


def run(floor: float, iterations: int, segments: int, seed: int) -> dict:
    model = MDGPS(
        "SuperBall-v0",
        n_segments=segments,
        n_iterations=iterations,
        policy_train_steps=2000,
        min_step_mult=floor,
        dynamics_regularization=0.1,  # SuperBall's (zoo_configs/mdgps.yml), as results/ ran
        dynamics_prior_kwargs={"projection_dim": 16},
        seed=seed,
    )
    rows: list[dict] = []
    record = model._record_iteration

    def logged(k, data, stats, loss):  # read the per-iteration figures as they are logged
        record(k, data, stats, loss)
        last = 1 + max(seg for _, seg in data)  # distance at the end of the last segment
        per_face = [float(np.mean(data[c, last - 1]["distance"])) for c in range(6)]
        rows.append(
            {
                "iteration": k,
                "active_segments": last,
                "distance_per_face": per_face,
                "step_mult_mean": float(model.step_mult.mean()),
                "policy_loss": loss,
            }
        )
        print(f"  floor {floor:g} it {k}: {5 * last} s distance {np.mean(per_face):.3f} m")

    model._record_iteration = logged
    t0 = time.perf_counter()
    model.learn()
    wall = time.perf_counter() - t0
    per_face = [rolled_60s(model, face) for face in range(6)]
    return {
        "min_step_mult": floor,
        "wall_s": wall,
        "iterations": rows,
        "global_policy_60s_distance_per_face": per_face,
        "global_policy_60s_distance_mean": float(np.mean(per_face)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--floors", type=float, nargs="+", default=[0.1, 1.0])
    parser.add_argument("--segments", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    runs = [run(f, args.iterations, args.segments, args.seed) for f in args.floors]
    for r in runs:
        print(
            f"min_step_mult {r['min_step_mult']:g}: 60 s per face "
            f"{np.round(r['global_policy_60s_distance_per_face'], 2).tolist()}, mean "
            f"{r['global_policy_60s_distance_mean']:.2f} m, training wall {r['wall_s']:.0f} s"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    payload = {"seed": args.seed, "segments": args.segments, "runs": runs}
    args.out.write_text(json.dumps(payload, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
