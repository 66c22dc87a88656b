"""Why the cart-pole's global policy left the reference for one iteration: its S-step, rerun.

CartPoleBalance-v0, seed 0, with the suite's defaults but ``s_step_history=0`` (the paper
code's S-step, on the current iteration's samples only): after iteration ``--iteration``
(0-based 25, the 26th) the deterministic global policy costs 2.24x the reference from its
mildest start while every other iteration from the 12th on stays within 1.25x.  This script
records that S-step's inputs (and the previous iteration's), then reruns it from the same
network on the same data:

* with the original minibatch draws (it must reproduce the excursion);
* with other draws (is it minibatch noise?);
* with 2x and 4x the minibatches (is the fit too short?);
* with every sample's precision replaced by the mean one (does the weighting starve a
  condition?);
* on the previous iteration's samples beside the current ones, each with its own targets
  (``s_step_history=1``: is one iteration's data too narrow?).

Each rerun reports the worst-to-reference ratio of every start.  Run:
``python benchmarks/mdgps_suite_excursion.py [--iteration 25] [--reseeds 10]``; writes
``benchmarks/results/mdgps_suite_excursion.json``.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import envs  # noqa: F401  (registers the tasks)
from envs.control_suite import policy_costs, reference_cost
from sb3_mdgps.mdgps import MDGPS
from sb3_mdgps.mdgps.supervised import train_global_policy

RESULTS = Path(__file__).parent / "results"
TASK = "CartPoleBalance-v0"


class _Recording(MDGPS):
    """MDGPS that keeps each final S-step's inputs and the network it started from."""

    def _s_step(self, data: Any, controllers: Any, remember: bool = False) -> float:
        if remember:
            obs, mu, prec = self._s_step_data(data, controllers)
            self.recorded[self._state["iteration"]] = {
                "obs": obs, "mu": mu, "prec": prec,
                "policy": copy.deepcopy(self.policy),
                "rng": copy.deepcopy(self._state["rng"].bit_generator.state),
                "residual": self._residual_var(data),
            }
        return super()._s_step(data, controllers, remember)


def rerun(model: MDGPS, env: gym.Env, reference: np.ndarray, rec: dict[str, Any],
          rng: np.random.Generator, obs: np.ndarray, mu: np.ndarray, prec: np.ndarray,
          n_steps: int) -> list[float]:
    """The recorded S-step from its starting network on (obs, mu, prec); the new policy's
    cost from every start over the reference."""
    policy = copy.deepcopy(rec["policy"])
    train_global_policy(policy, obs, mu, prec, np.ones(len(obs)), n_steps, model.batch_size,
                        rng, residual_var=rec["residual"], min_var=model.min_policy_var,
                        lr_decay=model.policy_lr_decay, var_precision=rec["prec"])
    own, model.policy = model.policy, policy
    try:
        H = model.n_segments * model.segment_steps
        return np.round(policy_costs(model, env, H) / reference, 3).tolist()
    finally:
        model.policy = own


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iteration", type=int, default=25, help="0-based iteration to rerun")
    p.add_argument("--reseeds", type=int, default=10)
    args = p.parse_args()
    th.set_num_threads(1)
    k = args.iteration
    t0 = time.perf_counter()
    env = gym.make(TASK)
    model = _Recording(TASK, n_iterations=k + 1, seed=0, s_step_history=0)
    model.recorded = {}
    model.learn()
    H = model.n_segments * model.segment_steps
    reference = np.array([reference_cost(env.unwrapped, c, H)[0]
                          for c in range(env.unwrapped.n_conditions)])
    rec, prev = model.recorded[k], model.recorded[k - 1]
    steps = model.policy_train_steps
    cur = (rec["obs"], rec["mu"], rec["prec"])

    def original_rng() -> np.random.Generator:
        rng = np.random.default_rng()
        rng.bit_generator.state = copy.deepcopy(rec["rng"])
        return rng

    out: dict[str, Any] = {"task": TASK, "seed": 0, "iteration": k,
                           "reference": reference.tolist()}
    out["run"] = np.round(policy_costs(model, env, H) / reference, 3).tolist()
    out["original_draws"] = rerun(model, env, reference, rec, original_rng(), *cur, steps)
    out["other_draws"] = [rerun(model, env, reference, rec, np.random.default_rng(s), *cur,
                                steps) for s in range(args.reseeds)]
    out["more_minibatches"] = {
        str(m): [rerun(model, env, reference, rec, np.random.default_rng(s), *cur, m * steps)
                 for s in range(3)] for m in (2, 4)}
    mean_prec = np.broadcast_to(rec["prec"].mean(axis=0), rec["prec"].shape).copy()
    out["mean_precision"] = [rerun(model, env, reference, rec, np.random.default_rng(s),
                                   rec["obs"], rec["mu"], mean_prec, steps) for s in range(3)]
    both = [np.concatenate([prev[key], rec[key]]) for key in ("obs", "mu", "prec")]
    out["with_previous_iteration"] = [rerun(model, env, reference, rec,
                                            np.random.default_rng(s), *both, steps)
                                      for s in range(4)]
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    worst = {name: (max(max(r) for r in v) if isinstance(v, list) and isinstance(v[0], list)
                    else max(v)) for name, v in out.items() if name in (
                        "run", "original_draws", "other_draws", "mean_precision",
                        "with_previous_iteration")}
    for name, v in out.items():
        print(f"{name}: {v}")
    print("worst ratio per variant:", worst)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "mdgps_suite_excursion.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
