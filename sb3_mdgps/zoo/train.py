"""Training runs: validate everything, then create the run folder, then learn.

A fresh run builds its envs and its model first (this is what validates the values of a
config: the algorithm's constructor checks them, and one probe env is reset on every initial
condition), and only then creates ``LOGDIR/<algo>/<env>_<n>/``, so a bad config never leaves
a half-written folder.  A resumed run reads the folder's ``config.yml`` and ``args.yml`` and
continues from its last checkpoint.

Every file of a run is written whole or not at all (:func:`~sb3_mdgps.zoo.runs.
write_then_rename`).  SIGINT or SIGTERM ends training at the next env step (MDGPS: back at its
last iteration boundary) with a checkpoint and the model saved there
(:class:`TrainingInterrupted`); a second signal stops at once.
"""

from __future__ import annotations

import dataclasses
import shutil
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch as th
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv

from sb3_mdgps.evaluation import EvalScenario
from sb3_mdgps.evaluation.harness import check_budget, resolve_scenario
from sb3_mdgps.run_folder.agent import load_model
from sb3_mdgps.zoo.callbacks import (
    BoundaryCheckpointCallback,
    HarnessEvalCallback,
    load_evaluations,
    truncate_evaluations,
)
from sb3_mdgps.zoo.config import (
    ConfigError,
    RunConfig,
    build_config,
    check_integer,
    parse_config,
)
from sb3_mdgps.zoo.environment import (
    VEC_ENVS,
    agent_env_kwargs,
    check_env_id,
    check_env_resets,
    make_vec_env,
    open_monitor_logs,
)
from sb3_mdgps.zoo.runs import (
    RunPaths,
    create_run,
    find_run,
    model_file_problem,
    write_text,
    write_then_rename,
)

#: Env ids whose evaluation scenarios are the Table I presets.
SUPERBALL_IDS = ("SuperBall-v0",)
#: torch/BLAS threads of ``train`` and ``evaluate`` unless ``--threads`` says otherwise: one
#: was the fastest for SAC and PPO on SuperBall-v0 (benchmarks/results/threads.json).
DEFAULT_THREADS = 1
#: Checkpoints of a run whose ``save_freq`` is not given: every tenth of its budget, at most
#: this many env steps apart (MDGPS's README run: every 3 iterations, under 2 minutes).
AUTO_SAVE_STEPS = 25_000


def auto_save_freq(n_timesteps: int) -> int:
    """The checkpoint interval of a run that does not set one (:data:`AUTO_SAVE_STEPS`)."""
    return max(1, min(n_timesteps // 10, AUTO_SAVE_STEPS))


class TrainingInterrupted(Exception):
    """Training stopped on a signal; its checkpoint and model were saved at ``steps``."""

    def __init__(self, paths: RunPaths, steps: int, signal_name: str) -> None:
        super().__init__(
            f"{signal_name}: stopped at {steps} env steps; saved {paths.checkpoint(steps)} "
            f"and {paths.model}; continue with train --resume"
        )
        self.paths, self.steps, self.signal_name = paths, steps, signal_name

    @property
    def exit_code(self) -> int:
        """The shell's code of a process ended by the signal (130 for SIGINT)."""
        return 128 + int(signal.Signals[self.signal_name])


@contextmanager
def limit_threads(threads: int) -> Iterator[None]:
    """torch and BLAS limited to ``threads`` threads (restored afterwards)."""
    from threadpoolctl import threadpool_limits

    before = th.get_num_threads()
    with threadpool_limits(limits=threads):
        th.set_num_threads(threads)
        try:
            yield
        finally:
            th.set_num_threads(before)


@contextmanager
def stop_on_signals(checkpoint: BoundaryCheckpointCallback) -> Iterator[None]:
    """The first SIGINT or SIGTERM asks ``checkpoint`` to stop training and save; a second
    one raises KeyboardInterrupt at once.  (Only the main thread can take signals; elsewhere
    nothing changes.)"""

    def handler(signum: int, frame: object) -> None:
        if checkpoint.stop_reason is not None:
            raise KeyboardInterrupt
        checkpoint.request_stop(signal.Signals(signum).name)
        print(f"{checkpoint.stop_reason}: saving a checkpoint at the next step "
              "(signal again to stop at once)", file=sys.stderr, flush=True)

    signals = (signal.SIGINT, signal.SIGTERM)
    try:
        previous = {s: signal.signal(s, handler) for s in signals}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@dataclass
class TrainOptions:
    """The runner's options (``args.yml`` of a run); see ``python -m sb3_mdgps.zoo train -h``.

    Frequencies are in env steps (summed over the ``n_envs`` envs); 0 disables.
    ``save_freq`` None: :func:`auto_save_freq` of the run's budget (set when it starts).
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
    save_freq: int | None = None
    vec_env: str = "dummy"
    device: str = "cpu"
    verbose: int = 1
    threads: int = DEFAULT_THREADS

    def check(self) -> None:
        """Clear errors for bad values, before anything is built or written."""
        for name, low in (("seed", 0), ("eval_freq", 0), ("save_freq", 0), ("eval_trials", 1),
                          ("eval_seed", 0), ("verbose", 0), ("threads", 1),
                          ("n_timesteps", 1)):
            value = getattr(self, name)
            if value is None and name in ("save_freq", "n_timesteps"):
                continue
            check_integer(name, value, low)
        try:
            check_budget(self.eval_trials, self.eval_seconds, ("eval_trials", "eval_seconds"))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        if self.vec_env not in VEC_ENVS:
            raise ConfigError(f"unknown vec_env {self.vec_env!r}; valid: {', '.join(VEC_ENVS)}")
        check_device(self.device)
        check_env_id(self.env)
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


def check_device(device: str) -> None:
    """A torch device name (``cpu``, ``cuda``, ``cuda:1``, ``auto``), refused before use."""
    if device == "auto":
        return
    try:
        th.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ConfigError(f"device must be a torch device such as cpu, cuda or auto, got "
                          f"{device!r} ({exc})") from None


def check_eval_env(scenario: EvalScenario, env_kwargs: dict[str, Any]) -> None:
    """Make sure the harness can evaluate on this env (it needs ``info["com"]`` and the
    control period), so a run does not fail at its first evaluation."""
    from sb3_mdgps.evaluation.harness import control_dt

    env, info = check_env_resets(scenario.env_id, {**scenario.env_kwargs, **env_kwargs})
    try:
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
    paths: RunPaths,
    config: RunConfig,
    options: TrainOptions,
    history: dict | None,
    on_evaluation: Callable[[int, float], bool] | None = None,
) -> list[BaseCallback]:
    """The checkpoints first (their callback also stops training on a signal)."""
    checkpoint = BoundaryCheckpointCallback(options.save_freq or 0, paths,
                                            config.info.replay_buffer, verbose=options.verbose)
    out: list[BaseCallback] = [checkpoint]
    if options.eval_freq:
        out.append(
            HarnessEvalCallback(
                options.eval_freq, paths.evaluations, eval_scenario(options.env,
                                                                    options.eval_scenario),
                agent_env_kwargs(config), options.eval_trials, options.eval_seconds,
                options.eval_seed, history=history, best_model=paths.best_model,
                verbose=options.verbose, stopped=lambda: checkpoint.stop_reason is not None,
                on_evaluation=on_evaluation,
            )
        )
    return out


def save_final(model: BaseAlgorithm, paths: RunPaths) -> None:
    """The run's model and VecNormalize statistics, each renamed into place (the model
    last), so a kill while saving leaves no half-written model."""
    norm = model.get_vec_normalize_env()
    if norm is not None:
        write_then_rename(paths.vecnormalize, lambda tmp: norm.save(str(tmp)))
    write_then_rename(paths.model, model.save)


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
    checkpoint = callbacks[0]
    assert isinstance(checkpoint, BoundaryCheckpointCallback)
    try:
        with stop_on_signals(checkpoint):
            model.learn(remaining, callback=callbacks, reset_num_timesteps=not resume,
                        tb_log_name=config.algo.upper())
    finally:
        model.logger.close()
    save_final(model, paths)
    if checkpoint.stop_reason is not None:
        raise TrainingInterrupted(paths, model.num_timesteps, checkpoint.stop_reason)


def probe_env(config: RunConfig) -> None:
    """Reset one env as configured on every initial condition, so that options the
    constructor accepts but the simulator cannot start from (gravity that tips the robot
    over) are refused before the run folder exists."""
    env, _ = check_env_resets(config.env_id, {**config.make_kwargs, **config.env_kwargs})
    env.close()


def train(
    options: TrainOptions,
    extra_callbacks: Sequence[BaseCallback] = (),
    on_evaluation: Callable[[int, float], bool] | None = None,
) -> RunPaths:
    """A fresh run; returns its folder.  Raises :class:`TrainingInterrupted` after saving
    when a signal stopped it.  ``on_evaluation`` (with ``eval_freq``): see
    :class:`~sb3_mdgps.zoo.callbacks.HarnessEvalCallback`."""
    options.check()
    config = build_config(
        options.algo, options.env, options.conf, options.variant, options.hyperparams,
        options.env_kwargs, options.n_timesteps,
    )
    if options.save_freq is None:
        options = dataclasses.replace(options, save_freq=auto_save_freq(config.n_timesteps))
    with limit_threads(options.threads):
        probe_env(config)
        try:
            venv = make_vec_env(config, options.seed, options.vec_env)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"cannot make {options.env} with {config.env_kwargs}: {exc}"
            ) from exc
        try:
            model = build_model(config, venv, options)
            if options.eval_freq:
                check_eval_env(eval_scenario(options.env, options.eval_scenario),
                               agent_env_kwargs(config))
            paths = create_run(options.log_folder, options.algo, options.env)
            write_text(paths.config, yaml.safe_dump(config.raw, sort_keys=True))
            write_text(paths.args, yaml.safe_dump(options.to_yaml(), sort_keys=True))
            open_monitor_logs(venv, paths.monitor)
            callbacks = (_callbacks(paths, config, options, None, on_evaluation)
                         + list(extra_callbacks))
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
    threads: int | None = None,
) -> RunPaths:
    """Continue run ``exp_id`` (0: the latest) from its last checkpoint up to its
    ``n_timesteps`` (or the larger ``n_timesteps`` given), with ``threads`` (default: the
    run's own).

    The continuation reseeds the envs with ``seed + checkpoint steps``, so it does not replay
    the random streams of the run's start; MDGPS keeps its own generator in the checkpoint.
    The monitor files are cut back to the checkpoint and the evaluations after it dropped.
    A run whose last checkpoint is its end but whose final model is missing or damaged (killed
    while saving it) gets the final model back from that checkpoint.
    """
    paths = find_run(log_folder, algo, env_id, exp_id)
    if not paths.args.is_file() or not paths.config.is_file():
        raise FileNotFoundError(f"{paths.root} has no {paths.args.name}/{paths.config.name}")
    saved = yaml.safe_load(paths.args.read_text())
    options = TrainOptions(**{**saved, "log_folder": str(log_folder)})
    if threads is not None:
        options.threads = threads
    options.check()
    raw = yaml.safe_load(paths.config.read_text())
    if n_timesteps is not None:
        raw["n_timesteps"] = n_timesteps
    config = parse_config(options.algo, options.env, raw, str(paths.config))
    steps = paths.checkpoints()
    if not steps:
        raise FileNotFoundError(f"{paths.root} has no checkpoint to resume from")
    last = steps[-1]
    if last >= config.n_timesteps:
        damage = model_file_problem(paths.model)
        if damage is None:
            raise ConfigError(
                f"{paths.root} is complete ({last} >= n_timesteps={config.n_timesteps} "
                "steps); pass a larger -n to train it further"
            )
        restore_final(paths, last)
        print(f"{paths.model} was not whole ({damage}); restored it from the checkpoint at "
              f"{last} steps, the run's end")
        return paths
    norm_path = paths.checkpoint(last, "vecnormalize_", "pkl")
    with limit_threads(options.threads):
        venv = make_vec_env(config, options.seed + last, options.vec_env,
                            normalize_stats=norm_path if config.normalize is not None else None)
        try:
            model = load_model(config.info.cls, paths.checkpoint(last), env=venv,
                               device=options.device)
            buffer = paths.checkpoint(last, "replay_buffer_", "pkl")
            if config.info.replay_buffer and buffer.is_file():
                model.load_replay_buffer(buffer)
            write_text(paths.config, yaml.safe_dump(config.raw, sort_keys=True))
            options.n_timesteps = config.n_timesteps
            write_text(paths.args, yaml.safe_dump(options.to_yaml(), sort_keys=True))
            open_monitor_logs(venv, paths.monitor, resume_from=last)
            history = truncate_evaluations(load_evaluations(paths.evaluations), last)
            callbacks = _callbacks(paths, config, options, history) + list(extra_callbacks)
            _learn(model, paths, config, options, callbacks, resume=True)
        finally:
            venv.close()
    return paths


def restore_final(paths: RunPaths, steps: int) -> None:
    """The final model (and VecNormalize statistics) copied from the checkpoint at
    ``steps``, renamed into place."""
    norm = paths.checkpoint(steps, "vecnormalize_", "pkl")
    if norm.is_file():
        write_then_rename(paths.vecnormalize, lambda tmp: shutil.copyfile(norm, tmp))
    write_then_rename(paths.model, lambda tmp: shutil.copyfile(paths.checkpoint(steps), tmp))

