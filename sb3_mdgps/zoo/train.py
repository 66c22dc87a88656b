"""Training runs: validate everything, then create the run folder, then learn.

A fresh run builds its envs and its model first (this is what validates the values of a
config: the algorithm's constructor checks them), and only then creates
``LOGDIR/<algo>/<env>_<n>/``, so a bad config never leaves a half-written folder.  A resumed
run reads the folder's ``config.yml`` and ``args.yml`` and continues from its last checkpoint.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv

from sb3_mdgps.evaluation import EvalScenario
from sb3_mdgps.evaluation.harness import resolve_scenario
from sb3_mdgps.zoo.callbacks import (
    BoundaryCheckpointCallback,
    HarnessEvalCallback,
    load_evaluations,
    truncate_evaluations,
)
from sb3_mdgps.zoo.config import ConfigError, RunConfig, build_config, parse_config
from sb3_mdgps.zoo.environment import VEC_ENVS, agent_env_kwargs, make_vec_env, open_monitor_logs
from sb3_mdgps.zoo.runs import RunPaths, create_run, find_run

#: Env ids whose evaluation scenarios are the Table I presets.
SUPERBALL_IDS = ("SuperBall-v0",)


@dataclass
class TrainOptions:
    """The runner's options (``args.yml`` of a run); see ``python -m sb3_mdgps.zoo train -h``.

    Frequencies are in env steps (summed over the ``n_envs`` envs); 0 disables.
    """

    algo: str
    env: str = "SuperBall-v0"
    conf: str | None = None
    variant: str | None = None
    n_timesteps: int | None = None
    seed: int = 0
    log_folder: str = "logs"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 0
    eval_trials: int = 5
    eval_seconds: float = 60.0
    eval_seed: int = 0
    eval_scenario: str | None = None
    save_freq: int = 0
    vec_env: str = "dummy"
    device: str = "cpu"
    verbose: int = 1

    def check(self) -> None:
        """Clear errors for bad values, before anything is built or written."""
        for name, low in (("seed", 0), ("eval_freq", 0), ("save_freq", 0), ("eval_trials", 1),
                          ("eval_seed", 0), ("verbose", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.n_timesteps is not None and not (
            isinstance(self.n_timesteps, int) and self.n_timesteps >= 1
        ):
            raise ConfigError(f"n_timesteps must be an integer >= 1, got {self.n_timesteps!r}")
        if not self.eval_seconds > 0:
            raise ConfigError(f"eval_seconds must be > 0, got {self.eval_seconds!r}")
        if self.vec_env not in VEC_ENVS:
            raise ConfigError(f"unknown vec_env {self.vec_env!r}; valid: {', '.join(VEC_ENVS)}")
        if self.eval_freq:
            eval_scenario(self.env, self.eval_scenario)

    def to_yaml(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def eval_scenario(env_id: str, name: str | None) -> EvalScenario:
    """The harness scenario: a Table I preset for SUPERball, the plain env otherwise."""
    if env_id in SUPERBALL_IDS:
        try:
            return resolve_scenario(name or "normal", env_id)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    if name is not None:
        raise ConfigError(f"eval scenarios are SuperBall-v0 presets; {env_id} takes none")
    return EvalScenario("default", {}, env_id)


def check_eval_env(scenario: EvalScenario, env_kwargs: dict[str, Any]) -> None:
    """Make sure the harness can evaluate on this env (it needs ``info["com"]`` and the
    control period), so a run does not fail at its first evaluation."""
    import gymnasium as gym

    from sb3_mdgps.evaluation.harness import control_dt

    env = gym.make(scenario.env_id, **{**scenario.env_kwargs, **env_kwargs})
    try:
        _, info = env.reset(seed=0)
        if "com" not in info:
            raise ConfigError(
                f"--eval-freq needs the harness, which reads the centre of mass from "
                f"info['com']; {scenario.env_id} does not provide it (info keys: {sorted(info)})"
            )
        try:
            control_dt(env)
        except AttributeError as exc:
            raise ConfigError(f"--eval-freq needs the harness: {exc}") from None
    finally:
        env.close()


def build_model(config: RunConfig, venv: VecEnv, options: TrainOptions) -> BaseAlgorithm:
    """The algorithm on ``venv``; a constructor's complaint becomes a :class:`ConfigError`."""
    try:
        return config.info.cls(
            config.policy, venv, seed=options.seed, verbose=options.verbose,
            device=options.device, **config.algo_kwargs,
        )
    except (TypeError, ValueError, AssertionError, KeyError) as exc:
        raise ConfigError(f"{config.algo} rejects the config of {config.env_id}: {exc}") from exc


def _callbacks(
    paths: RunPaths, config: RunConfig, options: TrainOptions, history: dict | None
) -> list[BaseCallback]:
    out: list[BaseCallback] = []
    if options.save_freq:
        out.append(BoundaryCheckpointCallback(options.save_freq, paths, config.info.replay_buffer,
                                              verbose=options.verbose))
    if options.eval_freq:
        out.append(
            HarnessEvalCallback(
                options.eval_freq, paths.evaluations, eval_scenario(options.env,
                                                                    options.eval_scenario),
                agent_env_kwargs(config), options.eval_trials, options.eval_seconds,
                options.eval_seed, history=history, best_model=paths.best_model,
                verbose=options.verbose,
            )
        )
    return out


def _learn(
    model: BaseAlgorithm,
    paths: RunPaths,
    config: RunConfig,
    options: TrainOptions,
    callbacks: list[BaseCallback],
    resume: bool,
) -> None:
    formats = ["tensorboard"] + (["stdout"] if options.verbose else [])
    model.set_logger(configure(str(paths.tensorboard), formats))
    remaining = config.n_timesteps - model.num_timesteps
    try:
        model.learn(remaining, callback=callbacks, reset_num_timesteps=not resume,
                    tb_log_name=config.algo.upper())
    finally:
        model.logger.close()
    model.save(paths.model)
    norm = model.get_vec_normalize_env()
    if norm is not None:
        norm.save(str(paths.vecnormalize))


def train(options: TrainOptions, extra_callbacks: Sequence[BaseCallback] = ()) -> RunPaths:
    """A fresh run; returns its folder."""
    options.check()
    config = build_config(
        options.algo, options.env, options.conf, options.variant, options.hyperparams,
        options.env_kwargs, options.n_timesteps,
    )
    try:
        venv = make_vec_env(config, options.seed, options.vec_env)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"cannot make {options.env} with {config.env_kwargs}: {exc}") from exc
    try:
        model = build_model(config, venv, options)
        if options.eval_freq:
            check_eval_env(eval_scenario(options.env, options.eval_scenario),
                           agent_env_kwargs(config))
        paths = create_run(options.log_folder, options.algo, options.env)
        paths.config.write_text(yaml.safe_dump(config.raw, sort_keys=True))
        paths.args.write_text(yaml.safe_dump(options.to_yaml(), sort_keys=True))
        open_monitor_logs(venv, paths.monitor, resume=False)
        callbacks = _callbacks(paths, config, options, None) + list(extra_callbacks)
        _learn(model, paths, config, options, callbacks, resume=False)
    finally:
        venv.close()
    return paths


def resume(
    log_folder: str | Path,
    algo: str,
    env_id: str,
    exp_id: int = 0,
    n_timesteps: int | None = None,
    extra_callbacks: Sequence[BaseCallback] = (),
) -> RunPaths:
    """Continue run ``exp_id`` (0: the latest) from its last checkpoint up to its
    ``n_timesteps`` (or the larger ``n_timesteps`` given).

    The continuation reseeds the envs with ``seed + checkpoint steps``, so it does not replay
    the random streams of the run's start; MDGPS keeps its own generator in the checkpoint.
    """
    paths = find_run(log_folder, algo, env_id, exp_id)
    if not paths.args.is_file() or not paths.config.is_file():
        raise FileNotFoundError(f"{paths.root} has no {paths.args.name}/{paths.config.name}")
    saved = yaml.safe_load(paths.args.read_text())
    options = TrainOptions(**{**saved, "log_folder": str(log_folder)})
    raw = yaml.safe_load(paths.config.read_text())
    if n_timesteps is not None:
        raw["n_timesteps"] = n_timesteps
    config = parse_config(options.algo, options.env, raw, str(paths.config))
    steps = paths.checkpoints()
    if not steps:
        raise FileNotFoundError(f"{paths.root} has no checkpoint to resume from")
    last = steps[-1]
    if last >= config.n_timesteps:
        raise ConfigError(
            f"{paths.root} is complete ({last} >= n_timesteps={config.n_timesteps} steps); "
            "pass a larger -n to train it further"
        )
    norm_path = paths.checkpoint(last, "vecnormalize_", "pkl")
    venv = make_vec_env(config, options.seed + last, options.vec_env,
                        normalize_stats=norm_path if config.normalize is not None else None)
    try:
        model = config.info.cls.load(paths.checkpoint(last), env=venv, device=options.device)
        buffer = paths.checkpoint(last, "replay_buffer_", "pkl")
        if config.info.replay_buffer and buffer.is_file():
            model.load_replay_buffer(buffer)
        paths.config.write_text(yaml.safe_dump(config.raw, sort_keys=True))
        options.n_timesteps = config.n_timesteps
        paths.args.write_text(yaml.safe_dump(options.to_yaml(), sort_keys=True))
        open_monitor_logs(venv, paths.monitor, resume=True)
        history = truncate_evaluations(load_evaluations(paths.evaluations), last)
        callbacks = _callbacks(paths, config, options, history) + list(extra_callbacks)
        _learn(model, paths, config, options, callbacks, resume=True)
    finally:
        venv.close()
    return paths
