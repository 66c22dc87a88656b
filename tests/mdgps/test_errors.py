"""Bad input gets a clear error naming what is wrong."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from envs.point_mass import PointMassEnv
from sb3_mdgps.mdgps import MDGPS, MDGPSPolicy, ProtocolError

FAST = dict(n_samples=2, segment_steps=4, policy_train_steps=2, batch_size=4, seed=0)


class _NoState(PointMassEnv):
    def _info(self) -> dict[str, Any]:
        return {}


class _BadCost(PointMassEnv):
    def cost(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, ...]:
        out = list(super().cost(X, U))
        out[3] = out[3][:, :2]  # lxx of the wrong shape
        return tuple(out)


class _LossySnapshot(PointMassEnv):
    def snapshot(self) -> np.ndarray:
        return super().snapshot() + 1e-3


class _Terminates(PointMassEnv):
    def step(self, action: np.ndarray) -> tuple:
        obs, r, _, trunc, info = super().step(action)
        return obs, r, self._t >= 2, trunc, info


def test_env_without_protocol_names_every_missing_member() -> None:
    with pytest.raises(ProtocolError) as err:
        MDGPS("Pendulum-v1")
    msg = str(err.value)
    assert "Pendulum" in msg
    for member in ("n_conditions", "snapshot()", "cost(X, U)"):
        assert member in msg


def test_missing_state_in_info() -> None:
    with pytest.raises(ProtocolError, match=r"info\['state'\]"):
        MDGPS(_NoState(), **FAST)


def test_wrong_cost_shape_names_the_output() -> None:
    model = MDGPS(_BadCost(), **FAST)
    with pytest.raises(ProtocolError, match=r"lxx of shape \(4, 2, 4\), expected \(4, 4, 4\)"):
        model.learn()


def test_inexact_snapshot_restore() -> None:
    model = MDGPS(_LossySnapshot(), segment_delay=0, **FAST)
    with pytest.raises(ProtocolError, match="did not restore the state"):
        model.learn()


def test_termination_inside_a_segment() -> None:
    model = MDGPS(_Terminates(), **FAST)
    with pytest.raises(ProtocolError, match="terminated at step 1 of a 4-step segment"):
        model.learn()


def test_a_dummy_vec_env_of_two_envs_runs_as_one() -> None:
    one = MDGPS(PointMassEnv(), **FAST).learn(total_timesteps=1)
    two = MDGPS(DummyVecEnv([PointMassEnv, PointMassEnv]), **FAST).learn(total_timesteps=1)
    np.testing.assert_array_equal(one.controllers[3][1].k, two.controllers[3][1].k)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n_samples": 0}, "n_samples"),
        ({"segment_steps": 2.5}, "segment_steps"),
        ({"n_segments": 0}, "n_segments"),
        ({"segment_delay": -1}, "segment_delay"),
        ({"init_var": 0.0}, "init_var"),
        ({"base_kl_step": -1.0}, "base_kl_step"),
        ({"min_step_mult": 2.0, "max_step_mult": 1.0}, "max_step_mult"),
        ({"noise_smoothing": -1.0}, "noise_smoothing"),
        ({"on_policy_from": -2}, "on_policy_from"),
        ({"batch_size": 0}, "batch_size"),
        ({"dynamics_regularization": -0.1}, "dynamics_regularization"),
        ({"step_rule": "mc"}, "step_rule"),
        ({"step_rule": "samples", "on_policy_from": None}, "step_rule"),
        ({"policy_var_rule": "fixed"}, "policy_var_rule"),
        ({"min_policy_var": -0.1}, "min_policy_var"),
        ({"min_policy_var": float("nan")}, "min_policy_var"),
        ({"s_step_history": -1}, "s_step_history"),
        ({"s_step_history": 1.5}, "s_step_history"),
        ({"s_step_history": True}, "s_step_history"),
        ({"c_step_policy_weight": 1.5}, "c_step_policy_weight"),
        ({"c_step_policy_weight": -0.1}, "c_step_policy_weight"),
        ({"c_step_policy_weight": float("nan")}, "c_step_policy_weight"),
    ],
)
def test_bad_hyperparameters_are_named(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        MDGPS("PointMass-v0", **kwargs)


def test_bad_total_timesteps() -> None:
    model = MDGPS("PointMass-v0", **FAST)
    with pytest.raises(ValueError, match="total_timesteps must be None or an int >= 1, got 0"):
        model.learn(total_timesteps=0)


def test_unknown_policy_name() -> None:
    with pytest.raises(ValueError, match="CnnPolicy"):
        MDGPS("CnnPolicy", "PointMass-v0")


def test_learn_without_env(tmp_path) -> None:
    model = MDGPS("PointMass-v0", **FAST)
    model.save(tmp_path / "m.zip")
    loaded = MDGPS.load(tmp_path / "m.zip")
    with pytest.raises(ValueError, match="no environment"):
        loaded.learn()


def test_set_env_with_other_condition_count() -> None:
    model = MDGPS("PointMass-v0", **FAST)
    with pytest.raises(ValueError, match="n_conditions=2"):
        model.set_env(PointMassEnv(starts=((1.0, 0.0), (0.0, 1.0))))


@pytest.mark.parametrize(
    "make",
    [
        lambda: MDGPS("PointMass-v0", **FAST),
        lambda: MDGPS("MlpPolicy", "PointMass-v0", **FAST),
        lambda: MDGPS(policy="MlpPolicy", env="PointMass-v0", **FAST),
        lambda: MDGPS(env="PointMass-v0", **FAST),
        lambda: MDGPS(MDGPSPolicy, gym.make("PointMass-v0"), **FAST),
        lambda: MDGPS(gym.make("PointMass-v0"), **FAST),
    ],
)
def test_constructor_forms(make) -> None:
    model = make()
    assert isinstance(model.policy, MDGPSPolicy)
    assert model.get_env().num_envs == 1


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"base_kl_step": float("inf")}, "base_kl_step must be a finite number > 0, got inf"),
        ({"noise_smoothing": float("inf")}, "noise_smoothing must be a finite number >= 0"),
        ({"dynamics_regularization": float("inf")}, "dynamics_regularization must be a finite"),
        ({"max_step_mult": float("inf")}, "max_step_mult must be a finite number >= 1"),
        ({"init_var": float("nan")}, "init_var must be a finite number > 0, got nan"),
        ({"learning_rate": float("inf")}, "learning_rate must be a finite number > 0"),
        ({"min_step_mult": True}, "min_step_mult must be a finite number > 0, got True"),
        ({"clip_actions": "no"}, "clip_actions must be True or False"),
    ],
)
def test_infinite_nan_and_bool_values_are_refused(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        MDGPS("PointMass-v0", **kwargs)


def test_load_refuses_an_env_with_another_condition_count(tmp_path) -> None:
    model = MDGPS("PointMass-v0", **FAST)
    model.save(tmp_path / "m.zip")
    with pytest.raises(ValueError, match="n_conditions=2, the model was trained with 4"):
        MDGPS.load(tmp_path / "m.zip", env=PointMassEnv(starts=((1.0, 0.0), (0.0, 1.0))))


@pytest.mark.parametrize("keep", [0.0, 0.5, 0.95])
def test_load_of_a_file_cut_short_is_a_clear_error(tmp_path, keep: float) -> None:
    model = MDGPS("PointMass-v0", **FAST)
    model.save(tmp_path / "m.zip")
    whole = (tmp_path / "m.zip").read_bytes()
    (tmp_path / "cut.zip").write_bytes(whole[: int(len(whole) * keep)])
    with pytest.raises(ValueError, match="is not a whole MDGPS save"):
        MDGPS.load(tmp_path / "cut.zip")
