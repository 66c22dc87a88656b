"""Training environments of a run: ``gym.make`` + Monitor + wrappers, vectorised.

The Monitor files are opened only once the run folder exists (:func:`open_monitor_logs`), so
building (and validating) the envs writes nothing.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from sb3_mdgps.run_folder import TRAINING_KWARGS
from sb3_mdgps.zoo.config import ConfigError, RunConfig
from sb3_mdgps.zoo.runs import monitor_t_start, truncate_monitor

VEC_ENVS: dict[str, type[VecEnv]] = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}


class LateMonitor(Monitor):
    """SB3's Monitor whose CSV file is opened later, by :meth:`open_log`."""

    def open_log(self, filename: str, override_existing: bool = True,
                 t_start: float | None = None) -> None:
        """Open the CSV (appending unless ``override_existing``); ``t_start`` (a resumed run's
        header time) keeps each episode's ``t`` counting from the run's first start."""
        if t_start is not None:
            self.t_start = float(t_start)
        env_id = self.env.spec.id if self.env.spec is not None else None
        self.results_writer = ResultsWriter(
            filename,
            header={"t_start": self.t_start, "env_id": str(env_id)},
            extra_keys=self.reset_keywords + self.info_keywords,
            override_existing=override_existing,
        )


def check_env_id(env_id: str) -> None:
    """A registered gymnasium id (``module:Env-v0`` imports ``module`` first), else a
    :class:`ConfigError` listing the registered ones of the same name's family."""
    module, _, name = env_id.rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ConfigError(f"env {env_id!r}: cannot import {module!r} ({exc})") from None
    try:
        gym.spec(name)
    except gym.error.Error as exc:
        ours = sorted(k for k, spec in gym.registry.items()
                      if str(spec.entry_point).startswith("envs."))
        raise ConfigError(f"unknown env {env_id!r} ({exc}); this package registers "
                          f"{', '.join(ours)}") from None


def check_env_resets(env_id: str, kwargs: dict[str, Any]) -> tuple[gym.Env, dict[str, Any]]:
    """``gym.make(env_id, **kwargs)`` reset on every initial condition it has (MDGPS's
    ``n_conditions``; else once): a value the constructor accepts but the simulator cannot
    start from is a :class:`ConfigError` now, not a crash in a run.  Returns the env (the
    caller closes it) and the info of its first reset."""
    try:
        env = gym.make(env_id, **kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"cannot make {env_id} with {kwargs}: {exc}") from None
    try:
        _, first = env.reset(seed=0)
        for c in range(int(getattr(env.unwrapped, "n_conditions", 0))):
            env.reset(seed=0, options={"condition": c})
    except (RuntimeError, ValueError, TypeError) as exc:
        env.close()
        raise ConfigError(f"{env_id} with {kwargs} cannot reset: {exc}") from None
    return env, first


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

    An algorithm with its own worker VecEnv (:attr:`~sb3_mdgps.zoo.algos.AlgoInfo.
    worker_vec_env`; MDGPS) gets it for ``n_envs > 1`` or ``vec_env="subproc"``: one worker
    process per env, and with one env a ``DummyVecEnv`` (all in this process).
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"unknown vec_env {vec_env!r}; valid: {', '.join(VEC_ENVS)}")
    if vec_env != "dummy" and not config.info.multi_env:
        raise ValueError(f"{config.algo} needs vec_env 'dummy', got {vec_env!r}")
    factories = [_env_factory(config, i, seed) for i in range(config.n_envs)]
    cls = VEC_ENVS[vec_env]
    workers = config.info.worker_vec_env
    if workers is not None and (config.n_envs > 1 or vec_env == "subproc"):
        cls = workers
    venv = cls(factories)
    if seed is not None:
        venv.seed(seed)
    if config.normalize is not None:
        if normalize_stats is not None:
            venv = VecNormalize.load(str(normalize_stats), venv)
        else:
            venv = VecNormalize(venv, **config.normalize)
    return venv


def open_monitor_logs(
    venv: VecEnv, stem: Callable[[int], Path], resume_from: int | None = None
) -> None:
    """Start each env's Monitor CSV ``stem(rank).monitor.csv``; resuming from the checkpoint
    at ``resume_from`` env steps (summed over the envs, which step in lockstep), each file is
    first cut back to the episodes that had ended by then, and appended to."""
    resume = resume_from is not None
    for rank in range(venv.num_envs):
        path = Path(f"{stem(rank)}.{Monitor.EXT}")
        t_start = None
        if resume and path.is_file():
            truncate_monitor(path, resume_from // venv.num_envs)
            t_start = monitor_t_start(path)
        venv.env_method("open_log", str(stem(rank)), not resume, t_start, indices=[rank])


def agent_env_kwargs(config: RunConfig) -> dict[str, Any]:
    """The env options an agent trained by this run needs at evaluation: the run's, less
    those that only shaped its training (:data:`~sb3_mdgps.run_folder.TRAINING_KWARGS`,
    domain randomisation), so its evaluations run on the scenario's own robot."""
    return {k: v for k, v in config.env_kwargs.items() if k not in TRAINING_KWARGS}
