"""Nothing lost: SIGINT/SIGTERM save a resumable checkpoint, a final model that is not whole
names the checkpoint to use, and resume restores it (PointMass-v0 and tiny SuperBall-v0
runs; the real signal handlers, signals sent to this process)."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.mdgps import MDGPS
from sb3_mdgps.zoo.cli import main
from sb3_mdgps.zoo.runs import monitor_episodes
from sb3_mdgps.zoo.train import TrainingInterrupted, TrainOptions, resume, train

TINY_PPO = {"n_steps": 64, "batch_size": 32, "n_epochs": 1}
MDGPS_HYPER = {"n_samples": 2, "segment_steps": 10, "policy_train_steps": 20,
               "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.Tanh)"}
PER_ITER = 4 * 2 * 10  # PointMass-v0: 4 conditions x 2 samples x 10 steps


class Signal(BaseCallback):
    """Sends ``signum`` to this process ``times`` times at env step ``at`` (a user's
    Ctrl-C, or a scheduler's SIGTERM)."""

    def __init__(self, at: int, signum: int = signal.SIGINT, times: int = 1) -> None:
        super().__init__()
        self.at, self.signum, self.times = at, signum, times

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            for _ in range(self.times):
                os.kill(os.getpid(), self.signum)
        return True


def _opts(tmp_path, algo: str, **kw) -> TrainOptions:
    return TrainOptions(algo=algo, env="PointMass-v0", log_folder=str(tmp_path), verbose=0, **kw)


def _policy_state(model) -> dict[str, th.Tensor]:
    return model.policy.state_dict()


def test_sigterm_inside_an_mdgps_iteration_checkpoints_its_boundary_and_resumes_exactly(
    tmp_path,
):
    n = 3 * PER_ITER
    reference = MDGPS.load(train(_opts(tmp_path / "ref", "mdgps", n_timesteps=n,
                                       hyperparams=MDGPS_HYPER)).model)
    with pytest.raises(TrainingInterrupted) as stopped:
        train(_opts(tmp_path, "mdgps", n_timesteps=n, save_freq=0, hyperparams=MDGPS_HYPER),
              extra_callbacks=[Signal(PER_ITER + 5, signal.SIGTERM)])
    assert stopped.value.exit_code == 128 + signal.SIGTERM
    run = tmp_path / "mdgps" / "PointMass-v0_1"
    # save_freq 0 checkpoints nothing on its own: the signal's checkpoint is at the boundary
    # of iteration 1, and the model saved beside it is the same state
    assert stopped.value.steps == PER_ITER
    assert sorted(p.name for p in run.glob("rl_model_*")) == [f"rl_model_{PER_ITER}_steps.zip"]
    at_stop = MDGPS.load(run / "PointMass-v0.zip")
    assert at_stop.iteration == 1 and at_stop.num_timesteps == PER_ITER
    resume(tmp_path, "mdgps", "PointMass-v0")
    final = MDGPS.load(run / "PointMass-v0.zip")
    assert final.iteration == reference.iteration == 3
    for (k, p), q in zip(_policy_state(final).items(), _policy_state(reference).values(),
                         strict=True):
        assert th.equal(p, q), k
    for c in range(4):
        np.testing.assert_array_equal(final.controllers[c][0].K, reference.controllers[c][0].K)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sigint_saves_where_ppo_and_sac_stop_and_resume_finishes(tmp_path, algo):
    hyper = dict(TINY_PPO) if algo == "ppo" else {"learning_starts": 50, "batch_size": 32}
    hyper["policy_kwargs"] = "dict(net_arch=[16])"
    opts = _opts(tmp_path, algo, n_timesteps=256, save_freq=0, hyperparams=hyper,
                 env_kwargs={"max_episode_steps": 40})
    with pytest.raises(TrainingInterrupted, match="continue with train --resume") as stopped:
        train(opts, extra_callbacks=[Signal(150)])
    # the signal came during step 150's callbacks: training ends at the next step
    assert stopped.value.steps == 151 and stopped.value.exit_code == 130
    run = tmp_path / algo / "PointMass-v0_1"
    assert (run / "rl_model_151_steps.zip").is_file() and (run / "PointMass-v0.zip").is_file()
    if algo == "sac":
        assert (run / "rl_model_replay_buffer_151_steps.pkl").is_file()
    resume(tmp_path, algo, "PointMass-v0")
    cls = PPO if algo == "ppo" else __import__("stable_baselines3").SAC
    assert cls.load(run / "PointMass-v0.zip").num_timesteps >= 256
    # the monitor lists each step once: three 40-step episodes by the checkpoint at 151,
    # then the resumed run's
    lengths = monitor_episodes(stopped.value.paths)["l"]
    assert list(lengths[:3]) == [40, 40, 40] and lengths.sum() <= 256


def test_a_second_signal_stops_at_once(tmp_path):
    opts = _opts(tmp_path, "ppo", n_timesteps=256, save_freq=0, hyperparams=TINY_PPO)
    with pytest.raises(KeyboardInterrupt):
        train(opts, extra_callbacks=[Signal(100, times=2)])
    assert not list((tmp_path / "ppo" / "PointMass-v0_1").glob("*.zip"))
    # the handlers are gone again: a signal now is the default KeyboardInterrupt
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.fixture
def superball_sac(tmp_path):
    conf = tmp_path / "sac.yml"
    conf.write_text(yaml.safe_dump({"SuperBall-v0": {
        "n_timesteps": 16, "learning_starts": 8, "batch_size": 8, "buffer_size": 100,
        "policy_kwargs": "dict(net_arch=[8])"}}))
    paths = train(TrainOptions(algo="sac", conf=str(conf), log_folder=str(tmp_path / "logs"),
                               save_freq=8, verbose=0))
    return paths


@pytest.mark.parametrize("damage", ["empty", "cut"])
def test_a_final_model_that_is_not_whole_names_the_checkpoint_and_resume_restores_it(
    superball_sac, capsys, damage
):
    paths, logs = superball_sac, str(superball_sac.root.parents[1])
    whole = paths.model.read_bytes()
    # what the in-place save of earlier versions left when killed: 0 bytes (MDGPS, PPO) or
    # a zip without its tail (SAC)
    paths.model.write_bytes(b"" if damage == "empty" else whole[: len(whole) // 2])
    evaluate = ["evaluate", "--algo", "sac", "-f", logs, "--n-trials", "1", "--seconds", "0.2"]
    assert main(evaluate) == 2
    err = capsys.readouterr().err
    assert "--load-checkpoint 16" in err and "Traceback" not in err
    assert main(["export", "--algo", "sac", "-f", logs, "--out", str(paths.root / "x")]) == 2
    assert "--load-checkpoint 16" in capsys.readouterr().err
    assert main(evaluate + ["--load-checkpoint", "16"]) == 0
    assert main(["train", "--algo", "sac", "-f", logs, "--resume"]) == 0
    assert "restored it from the checkpoint at 16 steps" in capsys.readouterr().out
    assert paths.model.read_bytes() == paths.checkpoint(16).read_bytes()
    assert main(evaluate) == 0
    assert main(["train", "--algo", "sac", "-f", logs, "--resume"]) == 2  # complete now
    assert "is complete" in capsys.readouterr().err


def test_no_temporary_files_are_left_and_every_file_is_whole(superball_sac):
    assert not list(superball_sac.root.rglob("*.tmp.*"))
    for name in ("SuperBall-v0.zip", "rl_model_8_steps.zip", "rl_model_16_steps.zip"):
        assert (superball_sac.root / name).stat().st_size > 0
