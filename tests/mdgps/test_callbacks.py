"""SB3 behaviour: env-step callbacks, early stop, timestep budgets, SB3's own callbacks,
progress bar, logger and tensorboard keys."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import pytest
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import configure

from sb3_mdgps.mdgps import MDGPS


class _Counter(BaseCallback):
    def __init__(self, stop_after: int | None = None) -> None:
        super().__init__()
        self.stop_after = stop_after
        self.rollouts = 0

    def _on_rollout_end(self) -> None:
        self.rollouts += 1

    def _on_step(self) -> bool:
        return self.stop_after is None or self.n_calls < self.stop_after


def test_on_step_per_env_step_and_iterations(fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs)
    expected = sum(model.steps_per_iteration(k) for k in range(3))
    cb = _Counter()
    model.learn(callback=cb)
    # 4 conditions x 3 samples x 6 steps, times 1 then 2 active segments.
    assert expected == 72 + 144 + 144
    assert cb.n_calls == model.num_timesteps == expected
    assert cb.rollouts == 3 and model.iteration == 3


def test_callback_returning_false_stops_training(fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs)
    cb = _Counter(stop_after=100)  # inside iteration 1's sampling
    model.learn(callback=cb)
    # iteration 1 was abandoned and its state untouched: its 28 steps are not counted and
    # the generator is back where the iteration started
    assert model.num_timesteps == 72
    assert model.iteration == 1


def test_total_timesteps_counts_env_steps(fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs)
    model.learn(total_timesteps=73)  # one iteration (72 steps) is not enough: run a second
    assert model.iteration == 2 and model.num_timesteps == 72 + 144
    model.learn(total_timesteps=100, reset_num_timesteps=False)
    assert model.iteration == 3 and model.num_timesteps == 72 + 144 + 144


def test_eval_and_checkpoint_callbacks_and_progress_bar(tmp_path: Path, fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs)
    eval_cb = EvalCallback(
        gym.make("PointMass-v0", max_episode_steps=12),
        eval_freq=100,
        n_eval_episodes=2,
        best_model_save_path=str(tmp_path / "best"),
        log_path=str(tmp_path / "eval"),
        verbose=0,
    )
    ckpt = CheckpointCallback(save_freq=150, save_path=str(tmp_path / "ckpt"), name_prefix="m")
    model.learn(callback=[eval_cb, ckpt], progress_bar=True)
    assert eval_cb.evaluations_timesteps == [100, 200, 300]
    assert eval_cb.best_mean_reward > -float("inf")
    assert (tmp_path / "best" / "best_model.zip").exists()
    saved = sorted(p.name for p in (tmp_path / "ckpt").iterdir())
    assert saved == ["m_150_steps.zip", "m_300_steps.zip"]
    assert MDGPS.load(tmp_path / "ckpt" / "m_300_steps.zip").iteration == 2


def test_logger_records_per_iteration_keys(tmp_path: Path, fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn()
    with open(tmp_path / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    keys = set(rows[-1])
    for key in (
        "rollout/cost_c0",
        "rollout/cost_c3",
        "rollout/distance_mean",
        "rollout/ep_rew_mean",
        "train/kl_c0_s1",
        "train/eta_c2_s0",
        "train/step_mult_c1_s1",
        "train/kl_mean",
        "train/laplace_cost_c0_s0",
        "train/predicted_cost_mean",
        "train/eta_mean",
        "train/step_mult_mean",
        "train/policy_loss",
        "time/iterations",
    ):
        assert key in keys, key
    assert [int(r["time/iterations"]) for r in rows] == [1, 2, 3]
    assert all(float(r["rollout/cost_c0"]) > 0 for r in rows)


def test_tensorboard_log(tmp_path: Path, fast_kwargs: dict) -> None:
    pytest.importorskip("tensorboard")
    fast_kwargs["n_iterations"] = 1
    MDGPS("PointMass-v0", tensorboard_log=str(tmp_path), **fast_kwargs).learn()
    events = list((tmp_path / "MDGPS_1").glob("events.out.tfevents.*"))
    assert len(events) == 1 and events[0].stat().st_size > 0
