"""Saved stable-baselines3 models as agents: PPO and SAC on SuperBall-v0 (the model-free
baselines), and any saved policy of PPO, SAC or MDGPS with its observation normaliser.

:func:`train_sb3` trains one on the env with given options and saves ``<path>.zip`` with a
``<path>.json`` beside it naming the algorithm and the env options, which
:func:`load_sb3_agent` reads back into an :class:`~sb3_mdgps.agents.base.SB3Agent`;
:func:`save_policy_agent` / :func:`load_policy_agent` do the same for the policy alone.
"""

from __future__ import annotations

import json
import pickle
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

from sb3_mdgps.agents.base import SB3Agent

#: Algorithms :func:`train_sb3` offers (SB3 class names, lower case).
ALGOS = ("ppo", "sac")


def algo_class(algo: str) -> type:
    """SB3 algorithm class by name; "mdgps" is this package's (saved with SB3's format)."""
    if algo == "mdgps":
        import sb3_mdgps.mdgps as mdgps

        if not hasattr(mdgps, "MDGPS"):
            raise ImportError("sb3_mdgps.mdgps provides no MDGPS algorithm class to load")
        return mdgps.MDGPS
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if algo not in classes:
        raise ValueError(f"unknown algo {algo!r}; valid algos: {', '.join(ALGOS)}, mdgps")
    return classes[algo]


def train_sb3(
    algo: str,
    total_timesteps: int,
    env_kwargs: Mapping[str, Any] | None = None,
    env_id: str = "SuperBall-v0",
    seed: int = 0,
    save_path: str | Path | None = None,
    algo_kwargs: Mapping[str, Any] | None = None,
) -> SB3Agent:
    """Train ``algo`` ("ppo" or "sac") for ``total_timesteps`` env steps; save if asked."""
    if total_timesteps < 1:
        raise ValueError(f"total_timesteps must be >= 1, got {total_timesteps}")
    cls = algo_class(algo)
    kwargs = dict(env_kwargs or {})
    env = gym.make(env_id, **kwargs)
    try:
        model = cls("MlpPolicy", env, seed=seed, verbose=0, **dict(algo_kwargs or {}))
        model.learn(total_timesteps=total_timesteps)
    finally:
        env.close()
    agent = SB3Agent(model, kwargs)
    if save_path is not None:
        save_sb3_agent(agent, algo, save_path, env_id=env_id, total_timesteps=total_timesteps)
    return agent


def _json_ready(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    def scalar(v: Any) -> bool:
        return isinstance(v, str | int | float | bool | None)

    bad = {k: v for k, v in kwargs.items()
           if not (scalar(v) or (isinstance(v, list | tuple) and all(map(scalar, v))))}
    if bad:
        raise TypeError(f"env options must be JSON scalars or lists of them, got {bad}")
    return dict(kwargs)


def _write_description(path: Path, meta: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``<path>.json`` beside the saved ``<path>.zip``; return both paths."""
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    return path.with_suffix(".zip"), path.with_suffix(".json")


def _read_description(path: Path, what: str) -> dict[str, Any]:
    """Read the ``<path>.json`` saved beside ``what`` (``"model"``, ``"policy"``)."""
    meta_path = path.with_suffix(".json")
    if not meta_path.is_file():
        raise FileNotFoundError(f"no {what} description {meta_path} beside the {what}")
    return json.loads(meta_path.read_text())


def save_sb3_agent(
    agent: SB3Agent, algo: str, path: str | Path, **metadata: Any
) -> tuple[Path, Path]:
    """Save the model to ``<path>.zip`` and its description to ``<path>.json``."""
    path = Path(path).with_suffix("")
    path.parent.mkdir(parents=True, exist_ok=True)
    agent.model.save(path.with_suffix(".zip"))
    meta = {"kind": "sb3", "algo": algo, "env_kwargs": _json_ready(agent.env_kwargs), **metadata}
    return _write_description(path, meta)


def load_sb3_agent(path: str | Path) -> SB3Agent:
    """Load an agent saved by :func:`save_sb3_agent` (``path`` with or without suffix)."""
    path = Path(path).with_suffix("")
    meta = _read_description(path, "model")
    model = algo_class(meta["algo"]).load(path.with_suffix(".zip"), device="cpu")
    return SB3Agent(model, meta.get("env_kwargs", {}))


def _policy_alias(algo: str, policy: Any) -> str:
    """The name under which ``algo`` knows ``policy``'s class (``"MlpPolicy"``, ...)."""
    aliases = getattr(algo_class(algo), "policy_aliases", {})
    for name, cls in aliases.items():
        if type(policy) is cls:
            return name
    raise ValueError(
        f"{type(policy).__name__} is none of {algo}'s policy aliases ({', '.join(aliases)})"
    )


def save_policy_agent(
    agent: SB3Agent,
    algo: str,
    path: str | Path,
    normalizer_file: str | Path | None = None,
    **metadata: Any,
) -> tuple[Path, Path]:
    """Save only what acting needs: the policy (SB3's ``policy.save``) to ``<path>.zip``, a
    copy of the observation normaliser's statistics file ``normalizer_file`` (SB3's
    ``vecnormalize.pkl``, if the agent normalises) to ``<path>_vecnormalize.pkl``, and the
    description to ``<path>.json``.  A fraction of a full checkpoint: MDGPS's holds its
    local controllers and dynamics priors as well, hundreds of MB at SUPERball sizes."""
    path = Path(path).with_suffix("")
    normalises = getattr(agent, "obs_normalizer", None) is not None
    if normalises != (normalizer_file is not None):
        raise ValueError("normalizer_file must be given exactly when the agent normalises "
                         f"its observations (it does{'' if normalises else ' not'})")
    # the policy the model deploys (MDGPS's weight average with policy_averaging)
    policy = getattr(agent.model, "deployed_policy", None)
    if policy is None:
        policy = getattr(agent.model, "policy", agent.model)
    alias = _policy_alias(algo, policy)
    path.parent.mkdir(parents=True, exist_ok=True)
    policy.save(str(path.with_suffix(".zip")))
    if normalizer_file is not None:
        shutil.copyfile(normalizer_file, path.with_name(path.name + "_vecnormalize.pkl"))
    meta = {"kind": "policy", "algo": algo, "policy": alias,
            "env_kwargs": _json_ready(agent.env_kwargs), "obs_normalizer": normalises,
            **metadata}
    return _write_description(path, meta)


def load_vecnormalize(path: Path) -> Any:
    """VecNormalize statistics saved by SB3, without an env behind them (only for
    ``normalize_obs``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    with open(path, "rb") as f:
        stats = pickle.load(f)
    if not isinstance(stats, VecNormalize):
        raise TypeError(f"{path} holds {type(stats).__name__}, not VecNormalize statistics")
    stats.training = False
    return stats


def load_policy_agent(path: str | Path) -> SB3Agent:
    """Load an agent saved by :func:`save_policy_agent` (``path`` with or without suffix)."""
    path = Path(path).with_suffix("")
    meta = _read_description(path, "policy")
    aliases = getattr(algo_class(meta["algo"]), "policy_aliases", {})
    if meta.get("policy") not in aliases:
        raise ValueError(f"{path.with_suffix('.json')}: policy {meta.get('policy')!r} is none of "
                         f"{meta['algo']}'s policy aliases ({', '.join(aliases)})")
    policy = aliases[meta["policy"]].load(str(path.with_suffix(".zip")), device="cpu")
    policy.set_training_mode(False)
    normalizer = None
    if meta.get("obs_normalizer"):
        normalizer = load_vecnormalize(path.with_name(path.name + "_vecnormalize.pkl"))
    return SB3Agent(policy, meta.get("env_kwargs", {}), normalizer)
