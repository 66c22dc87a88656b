"""Training environments of a run: ``gym.make`` + Monitor + wrappers, vectorised.

The Monitor files are opened only once the run folder exists (:func:`open_monitor_logs`), so
building (and validating) the envs writes nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from sb3_mdgps.zoo.config import RunConfig

VEC_ENVS: dict[str, type[VecEnv]] = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}


class LateMonitor(Monitor):
    """SB3's Monitor whose CSV file is opened later, by :meth:`open_log`."""

    def open_log(self, filename: str, override_existing: bool = True) -> None:
        env_id = self.env.spec.id if self.env.spec is not None else None
        self.results_writer = ResultsWriter(
            filename,
            header={"t_start": self.t_start, "env_id": str(env_id)},
            extra_keys=self.reset_keywords + self.info_keywords,
            override_existing=override_existing,
        )


def _env_factory(config: RunConfig, rank: int, seed: int | None) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        env = gym.make(config.env_id, **config.make_kwargs, **config.env_kwargs)
        env = LateMonitor(env)
        for cls, kwargs in config.env_wrappers:
            env = cls(env, **kwargs)
        if seed is not None:
            env.action_space.seed(seed + rank)
        return env

    return make


def make_vec_env(
    config: RunConfig,
    seed: int | None,
    vec_env: str = "dummy",
    normalize_stats: Path | None = None,
) -> VecEnv:
    """The run's ``n_envs`` training envs (``VecNormalize`` on top when configured, with the
    statistics of ``normalize_stats`` when resuming).

    MDGPS needs a ``DummyVecEnv`` (it samples through the gymnasium env itself).
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"unknown vec_env {vec_env!r}; valid: {', '.join(VEC_ENVS)}")
    if vec_env != "dummy" and not config.info.multi_env:
        raise ValueError(f"{config.algo} needs vec_env 'dummy', got {vec_env!r}")
    factories = [_env_factory(config, i, seed) for i in range(config.n_envs)]
    venv = VEC_ENVS[vec_env](factories)
    if seed is not None:
        venv.seed(seed)
    if config.normalize is not None:
        if normalize_stats is not None:
            venv = VecNormalize.load(str(normalize_stats), venv)
        else:
            venv = VecNormalize(venv, **config.normalize)
    return venv


def open_monitor_logs(venv: VecEnv, stem: Callable[[int], Path], resume: bool) -> None:
    """Start each env's Monitor CSV ``stem(rank).monitor.csv`` (appending on resume)."""
    for rank in range(venv.num_envs):
        venv.env_method("open_log", str(stem(rank)), not resume, indices=[rank])


def agent_env_kwargs(config: RunConfig) -> dict[str, Any]:
    """The env options an agent trained by this run needs at evaluation."""
    return dict(config.env_kwargs)
