"""How far a policy rolls inside and beyond MDGPS's training horizon, 10 s window by window.

MDGPS trains on SuperBall-v0's six ring faces for two 5 s segments, 10 s in all, and Table I
runs the global policy for 60 s.  This script loads a checkpoint (a zoo run's
``rl_model_*_steps.zip``, ``best_model.zip`` or final model), runs its deterministic policy
for 60 s from each ring face under normal conditions, and reports the distance rolled along
the heading in each 10 s window, per face and averaged: the first window is the one training
saw.  ``--agent NAME`` runs instead an agent of a Table I models folder (``--models-dir``,
any kind: PPO and SAC with their observation normaliser, the open loop) or the
hand-engineered gait, on the env options it was trained with, so that other learners' gaits
compare window by window.  Writes benchmarks/results/mdgps_horizon.json (``--out``), one
entry per ``--label``.

    python benchmarks/mdgps_horizon.py --model logs/mdgps/SuperBall-v0_1/best_model.zip \
        [--label NAME] [--observation-mode full] [--seed 200]
        [--out benchmarks/results/mdgps_horizon.json]
    python benchmarks/mdgps_horizon.py --agent sac_full [--models-dir results/table1_ntrt/models]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from model_results import record_model_run  # noqa: E402  (benchmarks/)

import envs  # noqa: E402,F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS  # noqa: E402
from sb3_mdgps.evaluation.agents import specs_by_name  # noqa: E402

SECONDS, WINDOW_SECONDS, CONTROL_HZ = 60, 10, 10


def window_distances(model, env: gym.Env, seed: int) -> np.ndarray:
    """Distance along the heading in each 10 s window (faces, windows), trial seed+face;
    ``model`` is anything with stable-baselines3's ``predict``."""
    steps, per_window = SECONDS * CONTROL_HZ, WINDOW_SECONDS * CONTROL_HZ
    out = []
    for face in range(6):
        obs, info = env.reset(seed=seed + face, options={"face": face})
        marks = [info["distance"]]
        state, episode_start = None, np.ones(1, dtype=bool)
        for t in range(steps):
            action, state = model.predict(obs, state=state, episode_start=episode_start,
                                          deterministic=True)
            episode_start = np.zeros(1, dtype=bool)
            obs, _, terminated, truncated, info = env.step(action)
            if (t + 1) % per_window == 0:
                marks.append(info["distance"])
            if (terminated or truncated) and t + 1 < steps:
                raise RuntimeError(f"face {face}: the episode ended at step {t + 1}")
        out.append(np.diff(marks))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--model", help="an MDGPS checkpoint")
    which.add_argument("--agent", help="an agent of --models-dir, or hand_engineered")
    parser.add_argument("--models-dir", default="results/table1_ntrt/models")
    parser.add_argument("--label", default=None)
    parser.add_argument("--observation-mode", default="full")
    parser.add_argument("--seed", type=int, default=200)
    parser.add_argument("--out", default="benchmarks/results/mdgps_horizon.json")
    args = parser.parse_args()
    if args.model is not None:
        env = gym.make("SuperBall-v0", observation_mode=args.observation_mode)
        model = MDGPS.load(args.model, env=env, device="cpu")
        num_timesteps = int(model.num_timesteps)
    else:
        try:
            model = specs_by_name([args.agent], args.models_dir)[args.agent].build()
        except ValueError as exc:
            parser.error(str(exc))
        env = gym.make("SuperBall-v0", **model.env_kwargs)
        num_timesteps = None
    d = window_distances(model, env, args.seed)
    label = args.label or args.model or args.agent
    mean = d.mean(axis=0)
    steps = f" ({num_timesteps} env steps)" if num_timesteps is not None else ""
    print(f"{label}{steps}: 10 s windows {np.round(mean, 2)}, "
          f"60 s {d.sum(axis=1).mean():.2f} m; in the training horizon {mean[0]:.2f} m, "
          f"after it {mean[1:].mean():.2f} m per window")
    for face, row in enumerate(d):
        print(f"  face {face}: {np.round(row, 2)}")
    record_model_run(args.out, {
        "model": label,
        "num_timesteps": num_timesteps,
        "seed": args.seed,
        "window_seconds": WINDOW_SECONDS,
        "windows_per_face_m": np.round(d, 3).tolist(),
        "mean_windows_m": np.round(mean, 3).tolist(),
        "distance_60s_m": round(float(d.sum(axis=1).mean()), 3),
    })


if __name__ == "__main__":
    main()
