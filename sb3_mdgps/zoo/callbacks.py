"""Callbacks of the runner: checkpoints and harness evaluations at update boundaries.

Both act at ``on_rollout_start`` (and at the end of training), i.e. between one update and the
next data collection: for PPO between rollouts, for SAC between collection chunks, for MDGPS
between iterations.  A checkpoint taken there is a consistent state to resume from (MDGPS's
sample loop runs SB3's ``on_step`` inside an iteration, before its controllers are updated),
and an evaluation there sees the policy the algorithm would act with next.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.agents.base import SB3Agent
from sb3_mdgps.evaluation import EvalScenario, evaluate
from sb3_mdgps.zoo.runs import RunPaths, write_then_rename

#: Arrays of ``evaluations.npz``: SB3's EvalCallback names plus the harness's extras.
EVAL_KEYS = ("timesteps", "results", "ep_lengths", "walltime", "max_tension")


class BoundaryCheckpointCallback(BaseCallback):
    """SB3's checkpoint files (model, replay buffer, VecNormalize) every ``save_freq`` env
    steps, taken at the first update boundary past each multiple, and at the end.  Only the
    newest replay buffer is kept.

    :meth:`request_stop` (the runner's SIGINT/SIGTERM handler) ends training at the next env
    step, and the checkpoint of the end is then written even with ``save_freq`` 0 (which
    otherwise saves nothing): MDGPS goes back to its last iteration boundary when stopped
    inside one, PPO and SAC stop where they are, so the checkpoint resumes either way.
    """

    def __init__(self, save_freq: int, paths: RunPaths, save_replay_buffer: bool,
                 verbose: int = 0) -> None:
        super().__init__(verbose)
        if save_freq < 0:
            raise ValueError(f"save_freq must be >= 0, got {save_freq}")
        self.save_freq = int(save_freq)
        self.paths = paths
        self.save_replay_buffer = bool(save_replay_buffer)
        self._last_saved = -1
        self._next = 0
        #: Why training was asked to stop (a signal's name), None while it runs on.
        self.stop_reason: str | None = None

    def request_stop(self, reason: str) -> None:
        """End training at the next env step and checkpoint there."""
        self.stop_reason = reason

    def _on_training_start(self) -> None:
        # (num_timesteps is the model's from here on; in _init_callback it is still 0)
        self._last_saved = self.num_timesteps
        self._set_next(self.num_timesteps)

    def _set_next(self, steps: int) -> None:
        self._next = (steps // self.save_freq + 1) * self.save_freq if self.save_freq else -1

    def save(self) -> Path:
        # Each file is renamed into place and the model file comes last: a run killed while
        # saving keeps its previous checkpoint as the newest complete one (resume looks for
        # models).  (The model's count: the callback's own is that of the last on_step, and
        # MDGPS stopped inside an iteration has gone back to the boundary since.)
        steps = self.model.num_timesteps
        model_path = self.paths.checkpoint(steps)
        replay_buffer = getattr(self.model, "replay_buffer", None)
        keep_buffer = self.save_replay_buffer and replay_buffer is not None
        if keep_buffer:
            write_then_rename(self.paths.checkpoint(steps, "replay_buffer_", "pkl"),
                              self.model.save_replay_buffer)
        norm = self.model.get_vec_normalize_env()
        if norm is not None:
            write_then_rename(self.paths.checkpoint(steps, "vecnormalize_", "pkl"),
                              lambda tmp: norm.save(str(tmp)))
        write_then_rename(model_path, self.model.save)
        if keep_buffer:  # a buffer holds the whole history (hundreds of MB): keep the newest
            for old in self.paths.checkpoints():
                if old != steps:
                    self.paths.checkpoint(old, "replay_buffer_", "pkl").unlink(missing_ok=True)
        self._last_saved = steps
        self._set_next(steps)
        if self.verbose:
            print(f"checkpoint at {steps} steps: {model_path}")
        return model_path

    def _on_rollout_start(self) -> None:
        if self.save_freq and self.num_timesteps >= self._next:
            self.save()

    def _on_step(self) -> bool:
        return self.stop_reason is None

    def _on_training_end(self) -> None:
        if (self.save_freq or self.stop_reason) and self.model.num_timesteps != self._last_saved:
            self.save()


def load_evaluations(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``evaluations.npz`` (empty arrays if the file does not exist)."""
    if not path.is_file():
        return {}
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def truncate_evaluations(evals: dict[str, np.ndarray], max_steps: int) -> dict[str, np.ndarray]:
    """Keep the evaluations taken at or before ``max_steps`` (for a resumed run)."""
    if not evals:
        return {}
    keep = evals["timesteps"] <= max_steps
    return {k: v[keep] for k, v in evals.items()}


def save_evaluations(path: Path, evals: dict[str, np.ndarray]) -> None:
    """Write ``evaluations.npz`` whole or not at all (the file is replaced atomically)."""
    write_then_rename(path, lambda tmp: np.savez(tmp, **evals))


class HarnessEvalCallback(BaseCallback):
    """Evaluate the policy on the shared harness every ``eval_freq`` env steps.

    Each evaluation is :func:`sb3_mdgps.evaluation.evaluate` with the same seed, so every
    point of a learning curve is measured on the same trials.  ``evaluations.npz`` gets
    ``timesteps``, ``results`` (n, trials) distances along the heading in m, ``ep_lengths``
    (n, trials) steps, ``walltime`` (n,) seconds of training so far (evaluations excluded)
    and ``max_tension`` (n, trials) in N.

    :param history: evaluations of an interrupted run to continue (see ``--resume``).
    :param best_model: where to save the model whenever an evaluation's mean distance is the
        best so far (with its VecNormalize statistics beside it), as rl-baselines3-zoo keeps
        ``best_model.zip``; None saves nothing.
    :param stopped: whether training was stopped on a signal: then the end of training
        skips its evaluation (minutes on SUPERball), which a resumed run takes at its start.
    :param on_evaluation: called after each evaluation with the env steps and the mean
        distance (m); when it returns False, training stops at the next env step (the model
        is saved as at a normal end, and the end of training takes no further evaluation).
        The hyperparameter search reports to its pruner this way.
    """

    def __init__(
        self,
        eval_freq: int,
        path: Path,
        scenario: EvalScenario,
        env_kwargs: dict[str, Any],
        n_trials: int = 5,
        seconds: float = 60.0,
        seed: int = 0,
        history: dict[str, np.ndarray] | None = None,
        best_model: Path | None = None,
        verbose: int = 0,
        stopped: Callable[[], bool] | None = None,
        on_evaluation: Callable[[int, float], bool] | None = None,
    ) -> None:
        super().__init__(verbose)
        self.stopped = stopped or (lambda: False)
        self.on_evaluation = on_evaluation
        #: Whether ``on_evaluation`` asked to stop training.
        self.stop_requested = False
        if eval_freq < 1:
            raise ValueError(f"eval_freq must be >= 1, got {eval_freq}")
        self.eval_freq = int(eval_freq)
        self.path = Path(path)
        self.scenario = scenario
        self.env_kwargs = dict(env_kwargs)
        self.n_trials, self.seconds, self.seed = int(n_trials), float(seconds), int(seed)
        self._rows: dict[str, list[Any]] = {k: [] for k in EVAL_KEYS}
        if history:
            for key in EVAL_KEYS:
                self._rows[key] = list(history[key])
        self._wall_offset = float(self._rows["walltime"][-1]) if self._rows["walltime"] else 0.0
        self.best_model = None if best_model is None else Path(best_model)
        self.best_mean = max((float(np.mean(r)) for r in self._rows["results"]),
                             default=-np.inf)
        self._started = 0.0
        self._eval_time = 0.0

    @property
    def last_step(self) -> int:
        return int(self._rows["timesteps"][-1]) if self._rows["timesteps"] else -1

    def _on_training_start(self) -> None:
        # (num_timesteps is the model's from here on; in _init_callback it is still 0)
        self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self._started = time.perf_counter()
        if self.last_step < self.num_timesteps:
            self.run_evaluation()  # the starting policy (step 0 of a fresh run)

    def train_seconds(self) -> float:
        """Training time so far, without the time spent evaluating."""
        return self._wall_offset + time.perf_counter() - self._started - self._eval_time

    def run_evaluation(self) -> None:
        t0 = time.perf_counter()
        wall = self.train_seconds()
        norm = self.model.get_vec_normalize_env()
        agent = SB3Agent(self.model, self.env_kwargs, norm)
        result = evaluate(
            agent, self.scenario, n_trials=self.n_trials, seconds=self.seconds, seed=self.seed,
            env_id=self.scenario.env_id,
        )
        self._rows["timesteps"].append(self.num_timesteps)
        self._rows["results"].append(result.distances)
        self._rows["ep_lengths"].append([len(t.com_path) - 1 for t in result.trials])
        self._rows["walltime"].append(wall)
        self._rows["max_tension"].append([t.max_tension for t in result.trials])
        save_evaluations(self.path, {k: np.asarray(v) for k, v in self._rows.items()})
        mean = float(np.mean(result.distances))
        if mean > self.best_mean:
            self.best_mean = mean
            if self.best_model is not None:
                self._save_best(norm)
        self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self._eval_time += time.perf_counter() - t0
        std = float(np.std(result.distances))
        self.logger.record("eval/distance_mean", mean)
        self.logger.record("eval/distance_std", std)
        if self.verbose:
            print(f"eval at {self.num_timesteps} steps: distance {mean:.3f} +- {std:.3f} m")
        if self.on_evaluation is not None and self.on_evaluation(self.num_timesteps, mean) is False:
            self.stop_requested = True

    def _save_best(self, norm: Any) -> None:
        # the statistics first and the model last, each renamed into place, so a crash never
        # leaves half a best model
        if norm is not None:
            norm_path = self.best_model.with_name(self.best_model.stem + "_vecnormalize.pkl")
            write_then_rename(norm_path, lambda tmp: norm.save(str(tmp)))
        write_then_rename(self.best_model, self.model.save)

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self.run_evaluation()

    def _on_step(self) -> bool:
        return not self.stop_requested

    def _on_training_end(self) -> None:
        if self.last_step < self.num_timesteps and not (self.stopped() or self.stop_requested):
            self.run_evaluation()
