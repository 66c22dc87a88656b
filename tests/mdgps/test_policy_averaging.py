"""The deployed exponential average of the global policy's weights (policy_averaging)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.mdgps import MDGPS


class TrainedWeights(BaseCallback):
    """The trained network's weights at each iteration's start (the previous one's end)."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[dict[str, th.Tensor]] = []

    def _snapshot(self) -> None:
        self.seen.append({k: v.clone() for k, v in self.model.policy.state_dict().items()})

    def _on_rollout_start(self) -> None:
        if self.model.iteration > 0:
            self._snapshot()

    def _on_training_end(self) -> None:
        self._snapshot()

    def _on_step(self) -> bool:
        return True


def test_the_deployed_policy_is_the_exponential_average_of_the_trained_weights(fast_kwargs):
    beta = 0.6
    fast_kwargs.update(n_iterations=3, policy_averaging=beta)
    record = TrainedWeights()
    model = MDGPS("PointMass-v0", **fast_kwargs).learn(callback=record)
    assert len(record.seen) == 3
    expected = {k: v.clone() for k, v in record.seen[0].items()}
    for theta in record.seen[1:]:
        expected = {k: beta * expected[k] + (1 - beta) * v if v.is_floating_point() else v
                    for k, v in theta.items()}  # flags such as obs_norm_fitted are copied
    assert model.deployed_policy is model.averaged_policy
    for name, value in model.averaged_policy.state_dict().items():
        th.testing.assert_close(value, expected[name], msg=name)
    # the average is a different network from the trained one, and predict runs it
    obs = np.stack([model.env.observation_space.sample() for _ in range(8)])
    deployed, _ = model.predict(obs, deterministic=True)
    trained, _ = model.policy.predict(obs, deterministic=True)
    averaged, _ = model.averaged_policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(deployed, averaged)
    assert not np.allclose(deployed, trained)


def test_training_does_not_depend_on_the_average(fast_kwargs):
    fast_kwargs.update(n_iterations=2)
    plain = MDGPS("PointMass-v0", **fast_kwargs).learn()
    averaged = MDGPS("PointMass-v0", policy_averaging=0.5, **fast_kwargs).learn()
    for name, value in plain.policy.state_dict().items():
        th.testing.assert_close(value, averaged.policy.state_dict()[name], rtol=0, atol=0)
    assert plain.averaged_policy is None and plain.deployed_policy is plain.policy


def test_the_average_survives_save_and_load(tmp_path: Path, fast_kwargs):
    fast_kwargs.update(n_iterations=2, policy_averaging=0.5)
    model = MDGPS("PointMass-v0", **fast_kwargs).learn()
    model.save(tmp_path / "m")
    loaded = MDGPS.load(tmp_path / "m", env=gym.make("PointMass-v0"))
    assert loaded.policy_averaging == 0.5 and loaded.deployed_policy is loaded.averaged_policy
    for name, value in model.averaged_policy.state_dict().items():
        th.testing.assert_close(value, loaded.averaged_policy.state_dict()[name], rtol=0, atol=0)
    obs = np.stack([model.env.observation_space.sample() for _ in range(4)])
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  loaded.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize("beta", [-0.1, 1.0, float("nan")])
def test_bad_averaging_is_an_error_naming_it(beta):
    with pytest.raises(ValueError, match="policy_averaging"):
        MDGPS("PointMass-v0", policy_averaging=beta)
