"""Stable-baselines3 models as ``.load`` returns them, evaluated without a wrapper."""

import gymnasium as gym
import numpy as np
import pytest
from eval_envs import ROLLER

from envs.point_mass import PointMassEnv
from sb3_mdgps.agents import ConstantAgent, SB3Agent, as_agent, model_env_kwargs
from sb3_mdgps.evaluation import EvalScenario, evaluate, run_table


@pytest.fixture(scope="module")
def ppo_limited(tmp_path_factory):
    """A tiny PPO trained for 128 steps on SuperBall-v0's 12-D limited observation, saved."""
    from stable_baselines3 import PPO

    env = gym.make("SuperBall-v0", observation_mode="limited")
    try:
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                    policy_kwargs={"net_arch": [8]}, device="cpu")
        model.learn(128)
    finally:
        env.close()
    path = tmp_path_factory.mktemp("ppo") / "ppo_limited.zip"
    model.save(path)
    return path


def test_a_loaded_ppo_model_is_evaluated_in_the_mode_it_fits(ppo_limited):
    from stable_baselines3 import PPO

    model = PPO.load(ppo_limited, device="cpu")
    res = evaluate(model, "hilly", n_trials=1, seconds=1.0, seed=3)
    assert (res.agent, res.scenario, len(res.trials)) == ("PPO", "hilly", 1)
    assert res.trials[0].seconds == pytest.approx(1.0)
    # the same as naming the observation mode by hand
    wrapped = SB3Agent(model, {"observation_mode": "limited"})
    by_hand = evaluate(wrapped, "hilly", n_trials=1, seconds=1.0, seed=3)
    np.testing.assert_array_equal(res.trials[0].com_path, by_hand.trials[0].com_path)


def test_the_table_runner_takes_a_loaded_model(ppo_limited):
    from stable_baselines3 import PPO

    table = run_table({"ppo": PPO.load(ppo_limited, device="cpu")}, ["hilly"], n_trials=1,
                      seconds=0.5, seed=3, workers=1, progress=False)
    direct = evaluate(PPO.load(ppo_limited, device="cpu"), "hilly", n_trials=1, seconds=0.5,
                      seed=3, agent_name="ppo")
    assert table.agents == ["ppo"] and table.scenarios == ["hilly"]
    np.testing.assert_array_equal(table.cells[("ppo", "hilly")].trials[0].com_path,
                                  direct.trials[0].com_path)


def test_agent_objects_reach_the_table_runners_workers():
    scen = [EvalScenario("flat", {}, ROLLER)]
    agents = {"ahead": ConstantAgent([0.5, 0.0]), "back": ConstantAgent([-0.2, 0.0])}
    one = run_table(agents, scen, n_trials=2, seconds=1.0, workers=1, progress=False)
    two = run_table(agents, scen, n_trials=2, seconds=1.0, workers=2, progress=False)
    assert one.to_json() == two.to_json()
    assert one.cells[("ahead", "flat")].mean_distance == pytest.approx(0.5)


def test_a_model_that_fits_no_observation_mode_is_named():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", PointMassEnv(), n_steps=16, batch_size=16, seed=0, device="cpu")
    with pytest.raises(ValueError, match=r"\(4,\).*full \(36,\).*limited \(12,\).*state \(96,\)"):
        evaluate(model, "normal", n_trials=1, seconds=0.5)


def test_env_options_of_a_bare_model():
    class Model:
        def __init__(self, shape):
            self.observation_space = gym.spaces.Box(-1.0, 1.0, shape)

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(12, dtype=np.float32), state

    assert model_env_kwargs(Model((36,))) == {"observation_mode": "full"}
    assert model_env_kwargs(Model((96,))) == {"observation_mode": "state"}
    assert model_env_kwargs(Model((5,)), ROLLER) == {}  # other envs: no options
    agent = as_agent(Model((12,)))
    assert isinstance(agent, SB3Agent) and agent.env_kwargs == {"observation_mode": "limited"}
    gait = ConstantAgent(np.zeros(12), {"observation_mode": "state"})
    assert as_agent(gait) is gait  # an agent with env options is taken as it is
    with pytest.raises(TypeError, match="predict"):
        as_agent(object())
