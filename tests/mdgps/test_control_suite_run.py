"""MDGPS with default arguments on the control suite (envs.control_suite): the global policy's
worst start reaches 1.3x the reference optimum and stays within 1.5x for at least three times
the iterations it needed (issue #25's criterion; benchmarks/mdgps_suite.py measures it at
larger budgets)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

import envs  # noqa: F401  (registers the tasks)
from envs.control_suite import policy_costs, reference_cost
from sb3_mdgps.mdgps import MDGPS


class _WorstRatio(BaseCallback):
    """The worst start's cost / reference after every iteration."""

    def __init__(self, env: gym.Env, reference: np.ndarray, horizon: int) -> None:
        super().__init__()
        self.env, self.reference, self.horizon = env, reference, horizon
        self.worst: list[float] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.model.iteration > len(self.worst):
            self.worst.append(self._measure())

    def _measure(self) -> float:
        return float(np.max(policy_costs(self.model, self.env, self.horizon) / self.reference))


def worst_ratios(task: str, n_iterations: int, seed: int = 0) -> list[float]:
    """The worst start's ratio after each of ``n_iterations`` iterations of ``MDGPS(task)``."""
    th.set_num_threads(1)
    env = gym.make(task, obs_noise=0.0) if task == "BoundedIntegrator-v0" else gym.make(task)
    model = MDGPS(task, n_iterations=n_iterations, seed=seed)
    horizon = model.n_segments * model.segment_steps
    reference = np.array([reference_cost(env.unwrapped, c, horizon)[0]
                          for c in range(env.unwrapped.n_conditions)])
    cb = _WorstRatio(env, reference, horizon)
    model.learn(callback=cb)
    cb.worst.append(cb._measure())
    return cb.worst


def converged_and_stays(worst: list[float]) -> bool:
    """Reaches <= 1.3 after n iterations (``worst[n - 1]``) and stays <= 1.5 over at least
    the next 3n."""
    reached = next((i for i, w in enumerate(worst) if w <= 1.3), None)
    if reached is None:
        return False
    needed = reached + 1
    return len(worst) - needed >= 3 * needed and max(worst[reached:]) <= 1.5


def test_criterion_reads_the_trajectory() -> None:
    assert converged_and_stays([5.0, 1.2, 1.4, 1.3, 1.1, 1.0, 1.2, 1.0])
    assert not converged_and_stays([5.0, 1.2, 1.6, 1.3, 1.1, 1.0, 1.2, 1.0])  # rose above 1.5
    assert not converged_and_stays([5.0, 1.2, 1.3, 1.1, 1.0, 1.2, 1.0])  # 5 after 2, not 6
    assert not converged_and_stays([5.0, 2.0, 1.4])  # never within 1.3


def test_defaults_converge_on_the_bounded_integrator() -> None:
    worst = worst_ratios("BoundedIntegrator-v0", n_iterations=4)
    assert converged_and_stays(worst), worst


@pytest.mark.slow
@pytest.mark.parametrize(("task", "seed", "n_iterations"), [
    ("PendulumBalance-v0", 0, 64),  # within 1.3x from iteration 15, so at least 60
    ("CartPoleBalance-v0", 0, 64),  # from iteration 14
    ("CartPoleBalance-v0", 1, 52),  # from iteration 9
])
def test_defaults_converge_on_the_nonlinear_tasks(task: str, seed: int, n_iterations: int
                                                  ) -> None:
    """The runs of benchmarks/results/mdgps_suite.json (seed 0) and
    mdgps_suite_cartpole_seeds.json."""
    worst = worst_ratios(task, n_iterations=n_iterations, seed=seed)
    assert converged_and_stays(worst), worst
