"""MDGPS on worker processes: the same run for any number of workers, bit for bit, and a
worker that dies is an error naming it (PointMass-v0 and a tiny SuperBall-v0 run)."""

from __future__ import annotations

import os
import signal
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from envs.point_mass import PointMassEnv
from sb3_mdgps.mdgps import MDGPS, ProtocolError
from sb3_mdgps.mdgps.workers import MDGPSVecEnv, WorkerError

PER_ITER = 4 * 3 * 6  # PointMass-v0 with conftest.FAST: 4 conditions x 3 samples x 6 steps


def _fingerprint(model: MDGPS) -> dict[str, Any]:
    """Everything a run decides: policy (weights, normaliser, variance) and optimiser,
    controllers, step sizes, multipliers, step-rule numbers, the generator, the step count."""
    state = model._state
    return {
        "policy": {k: v.clone() for k, v in model.policy.state_dict().items()},
        "adam": [s["exp_avg"].clone() for s in model.policy.optimizer.state.values()],
        "controllers": [(c.K.copy(), c.k.copy(), c.cov.copy())
                        for row in state["controllers"] for c in row],
        "step_mult": state["step_mult"].copy(),
        "eta": state["eta"].copy(),
        "prev": [dict(p) if p else None for row in state["prev"] for p in row],
        "rng": state["rng"].bit_generator.state,
        "steps": model.num_timesteps,
    }


def _assert_same(a: dict[str, Any], b: dict[str, Any]) -> None:
    for k in a["policy"]:
        assert th.equal(a["policy"][k], b["policy"][k]), k
    for x, y in zip(a["adam"], b["adam"], strict=True):
        assert th.equal(x, y)
    for ca, cb in zip(a["controllers"], b["controllers"], strict=True):
        for x, y in zip(ca, cb, strict=True):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a["step_mult"], b["step_mult"])
    np.testing.assert_array_equal(a["eta"], b["eta"])
    assert a["prev"] == b["prev"] and a["rng"] == b["rng"] and a["steps"] == b["steps"]


def test_point_mass_run_is_the_same_for_one_and_two_workers(fast_kwargs: dict, tmp_path):
    serial = MDGPS("PointMass-v0", **fast_kwargs).learn()
    assert isinstance(serial.env, DummyVecEnv)
    reference = _fingerprint(serial)
    assert np.any(reference["controllers"][5][0] != 0)  # the controllers were updated
    two = MDGPS("PointMass-v0", n_envs=2, **{**fast_kwargs, "n_iterations": 1})
    try:
        assert isinstance(two.env, MDGPSVecEnv) and two.n_envs == 2
        two.learn()
        # a checkpoint taken with two workers continues with one, as the same run
        two.save(tmp_path / "one_iteration.zip")
        for _ in range(2):
            two.learn(reset_num_timesteps=False)
        _assert_same(reference, _fingerprint(two))
    finally:
        two.env.close()
    resumed = MDGPS.load(tmp_path / "one_iteration.zip", env=DummyVecEnv([PointMassEnv]))
    for _ in range(2):
        resumed.learn(reset_num_timesteps=False)
    _assert_same(reference, _fingerprint(resumed))


def test_make_vec_env_of_mdgps_workers_and_a_plain_subproc_vec_env(fast_kwargs: dict):
    venv = make_vec_env("PointMass-v0", n_envs=2, vec_env_cls=MDGPSVecEnv)
    try:
        model = MDGPS(venv, **{**fast_kwargs, "n_iterations": 1}).learn()
        assert model.iteration == 1
        # SB3's VecEnv methods still reach the workers' envs
        assert venv.get_attr("n_conditions") == [4, 4]
    finally:
        venv.close()
    plain = SubprocVecEnv([PointMassEnv])
    try:
        with pytest.raises(ProtocolError, match="MDGPSVecEnv"):
            MDGPS(plain, **fast_kwargs)
    finally:
        plain.close()
    with pytest.raises(ValueError, match="n_envs > 1 needs the env's id"):
        MDGPS(PointMassEnv(), n_envs=2)


def test_an_env_error_in_a_worker_is_raised_as_itself():
    with pytest.raises(ProtocolError, match="does not implement the MDGPS environment protocol"):
        MDGPS("Pendulum-v1", n_envs=2)


class _KillWorker(BaseCallback):
    """SIGKILLs worker ``i`` at env step ``at`` (a crash or the OOM killer)."""

    def __init__(self, at: int, i: int) -> None:
        super().__init__()
        self.at, self.i = at, i

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            self.pid = self.training_env.processes[self.i].pid
            os.kill(self.pid, signal.SIGKILL)
        return True


def test_a_killed_worker_is_an_error_naming_it(fast_kwargs: dict):
    model = MDGPS("PointMass-v0", n_envs=2, **fast_kwargs)
    kill = _KillWorker(PER_ITER + 3, 1)
    try:
        with pytest.raises(WorkerError, match=r"MDGPS worker 1 \(pid \d+\) was killed by signal 9 "
                                              r"while (sampling|fitting|the C-step)") as err:
            model.learn(callback=kill)
        assert f"pid {kill.pid}" in str(err.value) and "last checkpoint" in str(err.value)
        assert model.iteration == 1
        with pytest.raises(WorkerError, match="unusable"):
            model.learn()
    finally:
        model.env.close()  # stops the other worker instead of waiting on the dead one
    assert not any(p.is_alive() for p in model.env.processes)


SUPERBALL_TINY = dict(n_iterations=2, n_samples=2, segment_steps=6, n_segments=2,
                      segment_delay=1, policy_train_steps=10, batch_size=8, seed=0,
                      dynamics_prior_kwargs={"projection_dim": 8, "max_clusters": 4})


def test_superball_run_is_the_same_for_one_and_two_workers():
    serial = MDGPS("SuperBall-v0", **SUPERBALL_TINY).learn()
    two = MDGPS("SuperBall-v0", n_envs=2, **SUPERBALL_TINY)
    try:
        two.learn()
    finally:
        two.env.close()
    _assert_same(_fingerprint(serial), _fingerprint(two))
    assert set(two.last_timings) >= {"sampling", "fits", "c_steps", "s_step", "task_prior"}
