"""A trained model of a run as an agent of the evaluation harness."""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from sb3_mdgps.baselines.base import AgentState, SB3Agent
from sb3_mdgps.zoo.algos import get_algo
from sb3_mdgps.zoo.config import parse_config
from sb3_mdgps.zoo.environment import agent_env_kwargs
from sb3_mdgps.zoo.runs import RunPaths, model_file_problem


class ZooAgent(SB3Agent):
    """An SB3 model that sees observations as in training (``VecNormalize``d if it was)."""

    def __init__(
        self,
        model: BaseAlgorithm,
        env_kwargs: Mapping[str, Any] | None = None,
        obs_normalizer: VecNormalize | None = None,
    ) -> None:
        super().__init__(model, env_kwargs)
        self.obs_normalizer = obs_normalizer

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        if self.obs_normalizer is not None:
            # normalize_obs reads the running statistics without updating them
            observation = self.obs_normalizer.normalize_obs(observation)
        return super().predict(observation, state, episode_start, deterministic)


def load_vecnormalize(path: Path) -> VecNormalize:
    """VecNormalize statistics saved by SB3, without an env behind them (only for
    ``normalize_obs``)."""
    with open(path, "rb") as f:
        stats = pickle.load(f)
    if not isinstance(stats, VecNormalize):
        raise TypeError(f"{path} holds {type(stats).__name__}, not VecNormalize statistics")
    stats.training = False
    return stats


def load_run_agent(paths: RunPaths, checkpoint: int | str | None = None) -> ZooAgent:
    """The final model of a run, its checkpoint at ``checkpoint`` env steps, or with
    ``checkpoint="best"`` the model of its best evaluation during training."""
    import yaml

    if not paths.config.is_file() or not paths.args.is_file():
        raise FileNotFoundError(f"{paths.root} is not a run folder (no {paths.config.name})")
    args = yaml.safe_load(paths.args.read_text())
    config = parse_config(args["algo"], args["env"], yaml.safe_load(paths.config.read_text()),
                          str(paths.config))
    model_path, norm_path = model_files(paths, checkpoint)
    model = load_model(get_algo(config.algo).cls, model_path, device="cpu")
    normalizer = None
    if config.normalize is not None and config.normalize.get("norm_obs", True):
        normalizer = load_vecnormalize(norm_path)
    return ZooAgent(model, agent_env_kwargs(config), normalizer)


def model_files(paths: RunPaths, checkpoint: int | str | None = None) -> tuple[Path, Path]:
    """The model file of a run (final, ``checkpoint`` env steps, or ``"best"``) and the
    VecNormalize statistics file beside it (which exists only if the run normalised)."""
    if checkpoint is None:
        model_path, norm_path = paths.model, paths.vecnormalize
    elif checkpoint == "best":
        model_path, norm_path = paths.best_model, paths.best_vecnormalize
        if not model_path.is_file():
            raise FileNotFoundError(f"{paths.root} has no {model_path.name} (trained without "
                                    "--eval-freq?)")
    elif isinstance(checkpoint, str):
        raise ValueError(f"checkpoint must be a step count or 'best', got {checkpoint!r}")
    else:
        model_path = paths.checkpoint(checkpoint)
        norm_path = paths.checkpoint(checkpoint, "vecnormalize_", "pkl")
    damage = model_file_problem(model_path)
    if damage is not None:
        saved = paths.checkpoints()
        if isinstance(checkpoint, int):
            raise FileNotFoundError(f"cannot load the model {model_path}: {damage}; "
                                    f"checkpoints at steps: {saved or 'none'}")
        hint = (f"; use a checkpoint instead: --load-checkpoint {saved[-1]} (checkpoints at "
                f"steps: {saved}), or continue the run with train --resume"
                if saved else "; the run has no checkpoints")
        raise FileNotFoundError(
            f"cannot load the model {model_path}: {damage} (the run was stopped before it "
            f"was written, or killed while writing it){hint}"
        )
    return model_path, norm_path


def load_model(cls: type[BaseAlgorithm], path: Path, **kwargs: Any) -> BaseAlgorithm:
    """``cls.load(path)``, refusing a model file that is not whole with the reason."""
    damage = model_file_problem(path)
    if damage is not None:
        raise FileNotFoundError(f"model {path} cannot be loaded: {damage}")
    return cls.load(path, **kwargs)
