"""MDGPS learns: on the point mass the global policy, acting on noisy observations, reaches
the optimal (LQR) cost from every start within 10 % after a few iterations."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.mdgps import MDGPS, MDGPSPolicy
from tests.mdgps.helpers import optimal_cost, policy_costs


def test_global_policy_reaches_optimal_cost_from_every_start() -> None:
    T, L = 30, 2
    model = MDGPS(
        "PointMass-v0",
        n_iterations=3,
        n_samples=4,
        segment_steps=T,
        n_segments=L,
        segment_delay=1,
        policy_train_steps=400,
        # the default dynamics_regularization (0): with a relative ridge of 0.1 the worst start
        # stays at 2-6x the optimum (sb3_mdgps/mdgps/mdgps.py, DEFAULT_DYNAMICS_REGULARIZATION)
        seed=0,
    )
    eval_env = gym.make("PointMass-v0")
    optimum = np.array(
        [
            optimal_cost(eval_env.unwrapped, np.r_[s, 0.0, 0.0], L * T)
            for s in eval_env.unwrapped.starts
        ]
    )
    before = policy_costs(model, eval_env, L * T)
    model.learn()
    after = policy_costs(model, eval_env, L * T)
    ratio = after / optimum
    assert np.all(ratio <= 1.10), f"cost / optimum per start: {ratio}"
    assert np.all(before / optimum > 1.5)  # the untrained network is far from it
    assert model.iteration == 3


def test_policy_is_the_paper_mlp_on_observations() -> None:
    model = MDGPS("PointMass-v0", n_samples=2, segment_steps=5, seed=0)
    assert isinstance(model.policy, MDGPSPolicy)
    linears = [m for m in model.policy.mu_net if hasattr(m, "weight")]
    assert [m.out_features for m in linears] == [64, 64, 64, 2]
    assert linears[0].in_features == 4  # the observation, not the state


def test_segments_start_after_delay_and_chain_end_states(fast_kwargs: dict) -> None:
    fast_kwargs.update(n_iterations=1, segment_delay=2, on_policy_from=None)
    model = MDGPS("PointMass-v0", **fast_kwargs)
    assert [model.n_active_segments(k) for k in range(5)] == [1, 1, 2, 2, 2]
    samples = model._collect(_null_callback(model))
    assert len(samples[0]) == 1  # only segment 0 at iteration 0
    model._state["iteration"] = 2
    samples = model._collect(_null_callback(model))
    for per_condition in samples:
        first, second = per_condition
        for a, b in zip(first, second, strict=True):
            np.testing.assert_array_equal(b.X[0], a.X[-1])  # exact end state of segment 0


def test_local_controllers_sampled_before_on_policy_iteration(fast_kwargs: dict) -> None:
    # Initial controllers u ~ N(0, 1e-6 I): their actions are ~0 whatever the network says;
    # from on_policy_from on the actions follow the network's mean within its noise.
    fast_kwargs.update(n_iterations=2, on_policy_from=1, init_var=1e-6, segment_delay=5)
    model = MDGPS("PointMass-v0", **fast_kwargs)
    assert [model.uses_global_policy(k) for k in range(3)] == [False, True, True]
    rec = _Recorder()
    model.learn(callback=rec)
    per_iter = model.steps_per_iteration(0)
    a, pi, std = (np.array(v) for v in (rec.actions, rec.policy_means, rec.policy_std))
    assert np.max(np.abs(a[:per_iter])) < 5e-3
    assert np.max(np.abs(pi[:per_iter])) > 0.02  # the network's actions were not used
    assert np.all(np.abs(a[per_iter:] - pi[per_iter:]) <= 5 * std[per_iter:] + 1e-6)


class _Recorder(BaseCallback):
    """Records each sampled action with the global policy's mean and std at that moment."""

    def __init__(self) -> None:
        super().__init__()
        self.actions: list[np.ndarray] = []
        self.policy_means: list[np.ndarray] = []
        self.policy_std: list[np.ndarray] = []

    def _on_step(self) -> bool:
        self.actions.append(self.locals["actions"][0])
        self.policy_means.append(self.model.policy.mean_actions_numpy(self.locals["obs"][None])[0])
        self.policy_std.append(np.sqrt(self.model.policy.action_var.numpy()))
        return True


def test_exploration_noise_is_smooth_and_unit_variance() -> None:
    from sb3_mdgps.mdgps.noise import smoothed_noise

    n = smoothed_noise(np.random.default_rng(0), (2000, 40, 3), sigma=2.0)
    assert n.var() == pytest.approx(1.0, abs=0.03)
    for lag in (1, 2, 4):
        rho = np.mean(n[:, lag:] * n[:, :-lag])
        assert rho == pytest.approx(np.exp(-(lag**2) / 16.0), abs=0.03)  # exp(-k^2/(4 s^2))
    white = smoothed_noise(np.random.default_rng(0), (2000, 40, 3), sigma=0.0)
    assert abs(np.mean(white[:, 1:] * white[:, :-1])) < 0.02


def _null_callback(model: MDGPS) -> BaseCallback:
    """A callback that never stops, set up as learn() would."""
    _, callback = model._setup_learn(1, None)
    return callback


def test_snapshots_are_discarded_after_restore(fast_kwargs: dict) -> None:
    from envs.point_mass import PointMassEnv

    class Counting(PointMassEnv):
        taken = discarded = 0

        def snapshot(self) -> np.ndarray:
            Counting.taken += 1
            return super().snapshot()

        def discard_snapshot(self, snap: np.ndarray) -> None:
            Counting.discarded += 1

    fast_kwargs.update(n_iterations=2, segment_delay=1)
    MDGPS(Counting(), **fast_kwargs).learn()
    assert Counting.taken == Counting.discarded == 4 * 3  # iteration 1: one per sample
