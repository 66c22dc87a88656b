"""How big the global policy's weights are after each of SuperBall-v0's first iterations.

The first S-step imitates the zero-mean initial controllers, so its data gradient is zero and
only the weight decay moves the network.  With Adam and the decay added to the gradient (the
paper code's optimiser, kept by ``zoo_configs/mdgps.yml``) Adam normalises that decay into
steps of the full learning rate and every hidden weight ends near the smallest float32; what
happens next decides whether the network learns at all.  With AdamW the decay stays a decay.

For each setting, the zoo entry's MDGPS (``SuperBall-v0``, one worker) runs ``--iterations``
iterations and reports after each the largest absolute weight of every linear layer.
Settings: the optimiser (Adam as the zoo entry, or AdamW, MDGPS's default) times
``s_step_history`` (0 as the zoo entry, or 1, MDGPS's default).

Run: ``python benchmarks/superball_s_step_weights.py [--iterations 4] [--seed 0]``; writes
``benchmarks/results/superball_s_step_weights.json``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import envs  # noqa: E402, F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS  # noqa: E402
from sb3_mdgps.zoo.config import build_config  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "superball_s_step_weights.json"
OPTIMISERS = {"adam": "th.optim.Adam", "adamw": "th.optim.AdamW"}


def layer_maxima(model: MDGPS) -> list[float]:
    """Largest |weight| of each linear layer of the global policy's network."""
    return [float(m.weight.detach().abs().max()) for m in model.policy.mu_net
            if isinstance(m, th.nn.Linear)]


def run(optimiser: str, history: int, iterations: int, seed: int) -> dict:
    hyper = {"s_step_history": history,
             "policy_kwargs": f"dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU, "
                              f"optimizer_class={OPTIMISERS[optimiser]})"}
    config = build_config("mdgps", "SuperBall-v0", None, None, hyper, {}, None)
    make = functools.partial(gym.make, "SuperBall-v0", **config.make_kwargs, **config.env_kwargs)
    model = MDGPS(config.policy, DummyVecEnv([make]), seed=seed, device="cpu",
                  **{**config.algo_kwargs, "n_iterations": 1})
    t0 = time.perf_counter()
    maxima = []
    for _ in range(iterations):
        model.learn(reset_num_timesteps=False)
        maxima.append(layer_maxima(model))
        print(f"{optimiser}, s_step_history {history}, iteration {model.iteration}: "
              f"largest |weight| per layer {[f'{m:.1e}' for m in maxima[-1]]}", flush=True)
    return {"optimiser": optimiser, "s_step_history": history, "seed": seed,
            "largest_weight_per_layer": maxima, "wall_s": round(time.perf_counter() - t0, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    th.set_num_threads(1)
    runs = [run(opt, h, args.iterations, args.seed) for opt in OPTIMISERS for h in (0, 1)]
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps({"iterations": args.iterations, "runs": runs}, indent=2) + "\n")


if __name__ == "__main__":
    main()
