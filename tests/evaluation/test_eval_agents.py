"""Agents described in a models directory, built the way the table's workers build them."""

import json

import numpy as np
import pytest
import yaml

from sb3_mdgps.agents import OpenLoopMeanAgent, save_sb3_agent
from sb3_mdgps.agents.base import SB3Agent
from sb3_mdgps.evaluation import evaluate
from sb3_mdgps.evaluation.agents import NOISE_SCENARIOS, discover_specs


def test_a_models_directory_lists_its_agents(tmp_path):
    from stable_baselines3 import PPO

    from envs.point_mass import PointMassEnv

    OpenLoopMeanAgent({0: np.zeros((3, 12))}).save(tmp_path / "open_loop_mean")
    model = PPO("MlpPolicy", PointMassEnv(), n_steps=16, batch_size=16, seed=0)
    save_sb3_agent(SB3Agent(model, {"obs_noise": 0.0}), "ppo", tmp_path / "ppo_point")
    specs = {s.name: s for s in discover_specs(tmp_path)}
    assert sorted(specs) == ["open_loop_mean", "ppo_point"]
    assert specs["open_loop_mean"].skip == NOISE_SCENARIOS and specs["ppo_point"].skip == ()
    assert isinstance(specs["open_loop_mean"].build(), OpenLoopMeanAgent)
    assert specs["ppo_point"].build().env_kwargs == {"obs_noise": 0.0}
    (tmp_path / "broken.json").write_text(json.dumps({"kind": "zoo"}))
    with pytest.raises(ValueError, match="run"):
        discover_specs(tmp_path)


def test_a_zoo_run_is_an_agent_of_the_table(tmp_path):
    from sb3_mdgps.zoo.agent import load_run_agent
    from sb3_mdgps.zoo.train import TrainOptions, train

    conf = tmp_path / "ppo.yml"
    tiny = {"n_timesteps": 16, "n_steps": 8, "batch_size": 8, "n_epochs": 1,
            "normalize": True, "policy_kwargs": "dict(net_arch=[8])"}
    conf.write_text(yaml.safe_dump({"SuperBall-v0": tiny}))
    paths = train(TrainOptions(algo="ppo", conf=str(conf), n_timesteps=16,
                               log_folder=str(tmp_path / "logs"), verbose=0))
    models = tmp_path / "models"
    models.mkdir()
    run = paths.root.relative_to(tmp_path)
    (models / "ppo_zoo.json").write_text(json.dumps({"kind": "zoo", "run": f"../{run}"}))
    (spec,) = discover_specs(models)
    agent = spec.build()
    direct = evaluate(load_run_agent(paths), "normal", n_trials=1, seconds=0.3, seed=2)
    via_spec = evaluate(agent, "normal", n_trials=1, seconds=0.3, seed=2)
    np.testing.assert_array_equal(direct.trials[0].com_path, via_spec.trials[0].com_path)
    assert agent.obs_normalizer is not None  # the run's VecNormalize statistics came along


def test_agents_are_looked_up_by_name_among_the_builtins_and_a_models_directory(tmp_path):
    from sb3_mdgps.evaluation.agents import specs_by_name

    OpenLoopMeanAgent({0: np.zeros((3, 12))}).save(tmp_path / "open_loop_mean")
    specs = specs_by_name(["open_loop_mean", "hand_engineered"], tmp_path)
    assert list(specs) == ["open_loop_mean", "hand_engineered"]
    assert specs["open_loop_mean"].kind == "open_loop"
    assert specs["hand_engineered"].kind == "hand_engineered"
    with pytest.raises(ValueError, match=r"unknown agents \['sac_full'\]; available: "
                                         r"\['do_nothing', 'hand_engineered', 'open_loop_mean'\]"):
        specs_by_name(["hand_engineered", "sac_full"], tmp_path)
