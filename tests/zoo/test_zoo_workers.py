"""The runner's MDGPS on worker processes (``n_envs: 2``): a signal still stops at the
iteration boundary (the workers ignore it), a killed worker is an error naming it, and
either run resumes from its checkpoint to the same model as an uninterrupted run on one env
(PointMass-v0)."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.mdgps import MDGPS
from sb3_mdgps.mdgps.workers import MDGPSVecEnv, WorkerError
from sb3_mdgps.zoo.train import TrainingInterrupted, TrainOptions, resume, train

HYPER = {"n_samples": 2, "segment_steps": 10, "policy_train_steps": 20,
         "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.Tanh)"}
PER_ITER = 4 * 2 * 10  # PointMass-v0: 4 conditions x 2 samples x 10 steps
N = 3 * PER_ITER


class AtStep(BaseCallback):
    """At env step ``at``: SIGINT to every worker and then to this process (a Ctrl-C reaches
    the whole process group), or SIGKILL to worker 1 (``kill``)."""

    def __init__(self, at: int, kill: bool) -> None:
        super().__init__()
        self.at, self.kill = at, kill

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            venv = self.training_env
            assert isinstance(venv, MDGPSVecEnv) and venv.num_envs == 2
            if self.kill:
                os.kill(venv.processes[1].pid, signal.SIGKILL)
            else:
                for proc in venv.processes:
                    os.kill(proc.pid, signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)
        return True


def _opts(folder, **kw) -> TrainOptions:
    return TrainOptions(algo="mdgps", env="PointMass-v0", log_folder=str(folder), verbose=0,
                        n_timesteps=N, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> MDGPS:
    """The uninterrupted run, on one env in this process."""
    return MDGPS.load(train(_opts(tmp_path_factory.mktemp("ref"), hyperparams=HYPER)).model)


def _assert_same_model(a: MDGPS, b: MDGPS) -> None:
    assert a.iteration == b.iteration == 3 and a.num_timesteps == b.num_timesteps
    for (k, p), q in zip(a.policy.state_dict().items(), b.policy.state_dict().values(),
                         strict=True):
        assert th.equal(p, q), k
    for c in range(4):
        np.testing.assert_array_equal(a.controllers[c][0].K, b.controllers[c][0].K)


def test_sigint_with_workers_stops_at_the_boundary_and_resumes_exactly(tmp_path, reference):
    hyper = {**HYPER, "n_envs": 2}
    with pytest.raises(TrainingInterrupted) as stopped:
        train(_opts(tmp_path, save_freq=0, hyperparams=hyper),
              extra_callbacks=[AtStep(PER_ITER + 5, kill=False)])
    assert stopped.value.steps == PER_ITER and stopped.value.exit_code == 130
    resume(tmp_path, "mdgps", "PointMass-v0")
    _assert_same_model(MDGPS.load(stopped.value.paths.model), reference)


def test_a_killed_worker_names_it_and_the_run_resumes_from_its_checkpoint(tmp_path, reference):
    hyper = {**HYPER, "n_envs": 2}
    with pytest.raises(WorkerError, match=r"MDGPS worker 1 \(pid \d+\) was killed by signal 9"):
        train(_opts(tmp_path, save_freq=PER_ITER, hyperparams=hyper),
              extra_callbacks=[AtStep(2 * PER_ITER + 7, kill=True)])
    run = tmp_path / "mdgps" / "PointMass-v0_1"
    assert not (run / "PointMass-v0.zip").exists()  # no final model of a broken iteration
    assert (run / f"rl_model_{PER_ITER}_steps.zip").is_file()
    paths = resume(tmp_path, "mdgps", "PointMass-v0")
    _assert_same_model(MDGPS.load(paths.model), reference)
