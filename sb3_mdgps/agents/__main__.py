"""Train a stable-baselines3 baseline on SuperBall-v0 under the training conditions:
``python -m sb3_mdgps.agents --algo ppo --steps 100000 --out models/ppo_full``.

Writes ``<out>.zip`` and ``<out>.json`` (read by :mod:`sb3_mdgps.evaluation`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from sb3_mdgps.agents.sb3 import ALGOS, train_sb3


def main(argv: list[str] | None = None) -> None:
    """Train and save one SB3 baseline on SuperBall-v0."""
    p = argparse.ArgumentParser(prog="python -m sb3_mdgps.agents", description=__doc__)
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--steps", type=int, required=True, help="env steps to train for")
    p.add_argument("--out", type=Path, required=True, help="model path without suffix")
    p.add_argument("--observation-mode", default="full", choices=("full", "limited", "state"))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    torch.set_num_threads(1)  # small MLPs: one core is as fast and leaves the other free
    train_sb3(
        args.algo,
        args.steps,
        env_kwargs={"observation_mode": args.observation_mode},
        seed=args.seed,
        save_path=args.out,
    )
    print(f"wrote {args.out.with_suffix('.zip')} and {args.out.with_suffix('.json')}")


if __name__ == "__main__":
    main()
