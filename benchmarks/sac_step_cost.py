"""What a SAC env step costs on SuperBall-v0 across rl-zoo's batch sizes and networks (CPU).

rl-zoo's SAC search space draws batch sizes from 16 to 2048 and networks up to 400 x 300, with
one gradient step per env step (``gradient_steps = train_freq``).  On a GPU the batch size
hardly matters; on one CPU core it sets the price of a trial.  This script times, for each
(batch size, network), SAC's gradient steps (``model.train``) on a replay buffer filled from
SuperBall-v0, and one env step of the simulation, and reports the seconds per env step of
training (one gradient step + one env step) and the minutes a 60,000-step trial would take
at that rate.  Medians of ``--repeats`` timings, each of ``--steps`` gradient steps; all in
one process, one thread, so the ratios are measured side by side.

    python benchmarks/sac_step_cost.py [--steps 20] [--repeats 3]
        [--out benchmarks/results/sac_step_cost.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

import envs  # noqa: E402,F401  (registers SuperBall-v0)
from sb3_mdgps.zoo.search_spaces import SAC_BATCH_SIZES, SAC_NET_ARCHS  # noqa: E402

TRIAL_STEPS = 60_000
FILL_STEPS = 2_100  # more than the largest batch


def env_step_seconds(env: gym.Env, n: int, rng: np.random.Generator) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(rng.uniform(-1, 1, 12).astype(np.float32))
    return (time.perf_counter() - t0) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20, help="gradient steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default="benchmarks/results/sac_step_cost.json")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1:
        parser.error(f"--steps and --repeats must be >= 1, got {args.steps}, {args.repeats}")
    th.set_num_threads(1)
    rng = np.random.default_rng(0)
    env = gym.make("SuperBall-v0")
    env_s = float(np.median([env_step_seconds(env, 200, rng) for _ in range(args.repeats)]))
    print(f"env step: {env_s * 1e3:.1f} ms")
    rows = []
    for arch_name, arch in SAC_NET_ARCHS.items():
        model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": arch}, learning_starts=0,
                    buffer_size=10_000, seed=0, device="cpu")
        model.set_logger(configure(None, []))  # train() records its losses
        obs, _ = env.reset(seed=0)
        for _ in range(FILL_STEPS):  # random transitions: the cost does not depend on them
            action = rng.uniform(-1, 1, 12).astype(np.float32)
            next_obs, reward, term, trunc, info = env.step(action)
            model.replay_buffer.add(obs[None], next_obs[None], action[None],
                                    np.array([reward]), np.array([term]), [info])
            obs = next_obs if not (term or trunc) else env.reset()[0]
        for batch in SAC_BATCH_SIZES:
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                model.train(gradient_steps=args.steps, batch_size=batch)
                times.append((time.perf_counter() - t0) / args.steps)
            grad_s = float(np.median(times))
            per_step = grad_s + env_s
            rows.append({"net_arch": arch_name, "batch_size": batch,
                         "gradient_step_ms": round(grad_s * 1e3, 2),
                         "env_step_ms": round(env_s * 1e3, 2),
                         "training_ms_per_env_step": round(per_step * 1e3, 2),
                         "minutes_per_60k_trial": round(per_step * TRIAL_STEPS / 60, 1)})
            print(f"{arch_name:>6} {arch}, batch {batch:>4}: gradient step "
                  f"{grad_s * 1e3:6.1f} ms, {per_step * TRIAL_STEPS / 60:5.1f} min a trial")
    base = next(r for r in rows if r["net_arch"] == "paper" and r["batch_size"] == 256)
    for r in rows:
        r["relative_to_paper_256"] = round(r["training_ms_per_env_step"]
                                           / base["training_ms_per_env_step"], 2)
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} CPUs, 1 thread",
           "torch": th.__version__, "steps": args.steps, "repeats": args.repeats,
           "trial_steps": TRIAL_STEPS, "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
