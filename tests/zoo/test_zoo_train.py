"""Training runs end to end on PointMass-v0: layout, validation before writing, resume."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

from sb3_mdgps.mdgps import MDGPS
from sb3_mdgps.zoo.agent import load_vecnormalize
from sb3_mdgps.zoo.cli import main
from sb3_mdgps.zoo.config import ConfigError
from sb3_mdgps.zoo.runs import find_run, monitor_episodes
from sb3_mdgps.zoo.train import TrainOptions, resume, train

TINY_PPO = {"n_steps": 64, "batch_size": 32, "n_epochs": 1}


class Crash(BaseCallback):
    """Stops training with an error once ``after`` env steps are done (an interruption)."""

    def __init__(self, after: int) -> None:
        super().__init__()
        self.after = after

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.after:
            raise RuntimeError("simulated interruption")
        return True


class Record(BaseCallback):
    """Records what the model looks like when (re)training starts."""

    def __init__(self) -> None:
        super().__init__()
        self.start: dict = {}

    def _on_training_start(self) -> None:
        self.start["num_timesteps"] = self.model.num_timesteps
        self.start["params"] = [p.detach().clone() for p in self.model.policy.parameters()]
        buffer = getattr(self.model, "replay_buffer", None)
        self.start["buffer_size"] = None if buffer is None else buffer.size()

    def _on_step(self) -> bool:
        return True


def _opts(tmp_path, algo="ppo", **kw) -> TrainOptions:
    kw.setdefault("hyperparams", dict(TINY_PPO) if algo == "ppo" else {})
    return TrainOptions(algo=algo, env="PointMass-v0", log_folder=str(tmp_path), verbose=0, **kw)


def test_fresh_run_has_the_zoo_layout(tmp_path):
    paths = train(_opts(tmp_path, n_timesteps=256, save_freq=128, seed=3,
                        hyperparams={**TINY_PPO, "policy_kwargs": "dict(net_arch=[16])"}))
    assert paths.root == tmp_path / "ppo" / "PointMass-v0_1"
    for f in ("PointMass-v0.zip", "0.monitor.csv", "rl_model_128_steps.zip",
              "rl_model_256_steps.zip", "PointMass-v0/config.yml", "PointMass-v0/args.yml"):
        assert (paths.root / f).is_file(), f
    assert list(paths.tensorboard.glob("events.out.tfevents.*"))
    config = yaml.safe_load(paths.config.read_text())
    assert config["policy_kwargs"] == "dict(net_arch=[16])"  # saved as written
    assert config["n_timesteps"] == 256 and config["n_steps"] == 64
    args = yaml.safe_load(paths.args.read_text())
    assert TrainOptions(**args) == _opts(tmp_path, n_timesteps=256, save_freq=128, seed=3,
                                         hyperparams={**TINY_PPO,
                                                      "policy_kwargs": "dict(net_arch=[16])"})
    model = PPO.load(paths.model)
    assert model.num_timesteps == 256 and model.n_steps == 64
    assert model.policy.mlp_extractor.policy_net[0].out_features == 16
    # PointMass episodes are 100 steps: two finished in 256 steps
    assert list(monitor_episodes(paths)["l"]) == [100, 100]
    assert train(_opts(tmp_path, n_timesteps=64)).root.name == "PointMass-v0_2"


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"hyperparams": {"n_stepz": 3}}, "unknown hyperparameters"),
        ({"hyperparams": {"n_steps": -4}}, "n_steps must be an integer >= 1, got -4"),
        ({"hyperparams": {"n_steps": 1, "batch_size": 1}}, "ppo rejects the config"),
        ({"env_kwargs": {"mass": -1.0}}, "mass must be > 0"),
        ({"eval_freq": 10, "eval_scenario": "hilly"}, "eval scenarios are SuperBall-v0 presets"),
        ({"save_freq": -1}, "save_freq must be an integer >= 0"),
        ({"eval_freq": 10}, r"does not provide it \(info keys: \['distance', 'state'\]\)"),
    ],
)
def test_bad_config_or_options_write_nothing(tmp_path, kw, message):
    kw.setdefault("hyperparams", dict(TINY_PPO))
    with pytest.raises(ConfigError, match=message):
        train(_opts(tmp_path / "logs", n_timesteps=64, **kw))
    assert not (tmp_path / "logs").exists()


def test_cli_reports_bad_values_and_exit_code(tmp_path, capsys):
    code = main(["train", "--algo", "ppo", "--env", "PointMass-v0", "-f", str(tmp_path / "l"),
                 "-n", "64", "--hyperparams", "gamma:__import__('os')"])
    assert code == 2
    assert "only dict(key=value, ...) calls are allowed" in capsys.readouterr().err
    assert not (tmp_path / "l").exists()


def test_sac_resume_continues_from_the_last_checkpoint_with_its_replay_buffer(tmp_path):
    opts = _opts(tmp_path, "sac", n_timesteps=240, save_freq=80,
                 env_kwargs={"max_episode_steps": 40},
                 hyperparams={"learning_starts": 50, "batch_size": 32,
                              "policy_kwargs": "dict(net_arch=[16])"})
    with pytest.raises(RuntimeError, match="simulated interruption"):
        train(opts, extra_callbacks=[Crash(after=200)])
    run = tmp_path / "sac" / "PointMass-v0_1"
    assert not (run / "PointMass-v0.zip").exists()
    assert sorted(p.name for p in run.glob("rl_model_*")) == [
        "rl_model_160_steps.zip", "rl_model_80_steps.zip", "rl_model_replay_buffer_160_steps.pkl"
    ]
    # what a kill while saving the next checkpoint leaves: its unfinished model file
    (run / "rl_model_240_steps.tmp.zip").write_bytes(b"PK\x03\x04 cut short")
    record = Record()
    paths = resume(tmp_path, "sac", "PointMass-v0", extra_callbacks=[record])
    assert paths.root == run
    assert record.start["num_timesteps"] == 160
    assert record.start["buffer_size"] == 160  # the buffer came back with the model
    saved = SAC.load(run / "rl_model_160_steps.zip")
    for p, q in zip(record.start["params"], saved.policy.parameters(), strict=True):
        assert th.equal(p, q)
    final = SAC.load(paths.model)
    assert final.num_timesteps == 240
    # the monitor file was cut back to the checkpoint (the episode that ended at 200 steps
    # is replayed, not listed twice): six 40-step episodes in 240 steps
    assert list(monitor_episodes(paths)["l"]) == [40] * 6
    # the resumed monitor kept the run's first start: its end times run on, not from 0
    monitor = next(run.glob("*.monitor.csv"))
    times = [float(line.split(",")[2]) for line in monitor.read_text().splitlines()[2:]]
    assert len(times) == 6 and times == sorted(times)
    with pytest.raises(ConfigError, match="is complete"):
        resume(tmp_path, "sac", "PointMass-v0")


def test_mdgps_config_reaches_the_model_and_resume_keeps_its_iterations(tmp_path):
    hyper = {"n_samples": 2, "segment_steps": 10, "policy_train_steps": 20,
             "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.Tanh)"}
    per_iter = 4 * 2 * 10  # PointMass-v0: 4 conditions
    opts = _opts(tmp_path, "mdgps", n_timesteps=3 * per_iter, save_freq=per_iter,
                 hyperparams=hyper)
    with pytest.raises(RuntimeError, match="simulated interruption"):
        train(opts, extra_callbacks=[Crash(after=per_iter + 5)])
    run = tmp_path / "mdgps" / "PointMass-v0_1"
    assert [p.name for p in run.glob("rl_model_*")] == [f"rl_model_{per_iter}_steps.zip"]
    record = Record()
    resume(tmp_path, "mdgps", "PointMass-v0", extra_callbacks=[record])
    assert record.start["num_timesteps"] == per_iter
    model = MDGPS.load(run / "PointMass-v0.zip")
    assert model.iteration == 3 and model.num_timesteps == 3 * per_iter
    assert model.n_samples == 2 and model.segment_steps == 10
    layers = list(model.policy.modules())
    assert any(isinstance(m, nn.Tanh) for m in layers)
    assert [m.out_features for m in layers if isinstance(m, nn.Linear)] == [8, 2]
    assert np.isfinite(model.policy.action_var.numpy()).all()


def test_cli_train_parses_key_values_and_saves_them_as_written(tmp_path, capsys):
    code = main([
        "train", "--algo", "ppo", "--env", "PointMass-v0", "-f", str(tmp_path), "-n", "64",
        "--seed", "2", "--verbose", "0",
        "--hyperparams", "n_steps:64", "batch_size:32", "n_epochs:1", "learning_rate:lin_1e-3",
        "policy_kwargs:dict(net_arch=[16], activation_fn=nn.Tanh)",
        "--env-kwargs", "dt:0.05", "max_episode_steps:30",
    ])
    assert code == 0
    run = tmp_path / "ppo" / "PointMass-v0_1"
    assert f"run folder: {run}" in capsys.readouterr().out
    config = yaml.safe_load((run / "PointMass-v0" / "config.yml").read_text())
    assert config["policy_kwargs"] == "dict(net_arch=[16], activation_fn=nn.Tanh)"
    assert config["learning_rate"] == "lin_1e-3"
    assert config["env_kwargs"] == {"dt": 0.05, "max_episode_steps": 30}
    model = PPO.load(run / "PointMass-v0.zip")
    assert model.policy.activation_fn is nn.Tanh
    assert model.learning_rate(0.5) == pytest.approx(5e-4)
    assert list(monitor_episodes(find_run(tmp_path, "ppo", "PointMass-v0"))["l"]) == [30, 30]


def test_ppo_resume_restores_the_normalisation_statistics(tmp_path):
    opts = _opts(tmp_path, n_timesteps=192, save_freq=64,
                 hyperparams={**TINY_PPO, "normalize": "dict(norm_obs=True, norm_reward=False)"})
    with pytest.raises(RuntimeError, match="simulated interruption"):
        train(opts, extra_callbacks=[Crash(after=140)])
    run = tmp_path / "ppo" / "PointMass-v0_1"
    saved = load_vecnormalize(run / "rl_model_vecnormalize_128_steps.pkl")

    class Stats(BaseCallback):
        def _on_training_start(self) -> None:
            rms = self.model.get_vec_normalize_env().obs_rms
            self.count, self.mean = rms.count, rms.mean.copy()

        def _on_step(self) -> bool:
            return True

    stats = Stats()
    paths = resume(tmp_path, "ppo", "PointMass-v0", extra_callbacks=[stats])
    # the checkpoint's statistics, plus the one reset observation learn() starts from
    assert stats.count == pytest.approx(saved.obs_rms.count + 1)
    assert np.abs(stats.mean - saved.obs_rms.mean).max() < 0.05
    final = load_vecnormalize(paths.vecnormalize)
    assert final.obs_rms.count > saved.obs_rms.count  # and training went on updating them


@pytest.mark.parametrize("averaging", [0.0, 0.5])
def test_exported_mdgps_policy_acts_as_the_model(tmp_path, averaging):
    from sb3_mdgps.agents.sb3 import load_policy_agent
    from sb3_mdgps.zoo.export import export_run_policy

    paths = train(_opts(tmp_path, "mdgps", n_timesteps=240, seed=0,
                        hyperparams={"n_samples": 2, "segment_steps": 20, "n_segments": 1,
                                     "policy_train_steps": 20,
                                     "policy_averaging": averaging}))
    meta = export_run_policy(tmp_path, "mdgps", "PointMass-v0", tmp_path / "exp" / "pm")
    agent = load_policy_agent(meta)
    model = MDGPS.load(paths.model, device="cpu")
    # with averaging the deployed policy (the weights' average) is exported, not the trained
    assert (model.deployed_policy is model.policy) == (averaging == 0.0)
    obs = np.random.default_rng(0).normal(size=(5, *model.observation_space.shape))
    for o in obs.astype(np.float32):
        np.testing.assert_array_equal(agent.predict(o)[0], model.predict(o, deterministic=True)[0])
    trained = model.policy.predict(obs.astype(np.float32), deterministic=True)[0]
    deployed = model.predict(obs.astype(np.float32), deterministic=True)[0]
    assert model.iteration >= 2 and np.allclose(trained, deployed) == (averaging == 0.0)
    assert meta.stat().st_size < 2000 and (tmp_path / "exp" / "pm.zip").stat().st_size < 1e6
