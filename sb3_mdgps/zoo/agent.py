"""A trained model of a run as an agent of the evaluation harness, as the runner loads it.

The loading itself is :mod:`sb3_mdgps.run_folder.agent` (shared with the Table I runner); the
runner first validates the run's whole config, as it would to train it, and loads with the
class of its own algorithm registry (:mod:`sb3_mdgps.zoo.algos`), so an algorithm added there
is evaluated unchanged.
"""

from __future__ import annotations

from sb3_mdgps.agents.base import SB3Agent
from sb3_mdgps.agents.sb3 import load_vecnormalize
from sb3_mdgps.run_folder import agent as run_agent
from sb3_mdgps.run_folder.agent import load_model, model_files
from sb3_mdgps.run_folder.layout import RunPaths
from sb3_mdgps.zoo.config import RunConfig, parse_config

#: An SB3 model that sees observations as in training (the runner's name for
#: :class:`~sb3_mdgps.agents.base.SB3Agent`, which takes the observation normaliser).
ZooAgent = SB3Agent

__all__ = ["ZooAgent", "load_model", "load_run_agent", "load_vecnormalize", "model_files",
           "run_config"]


def run_config(paths: RunPaths) -> RunConfig:
    """The run's ``config.yml``, validated and parsed for its ``args.yml``'s algorithm and env
    (a :class:`~sb3_mdgps.zoo.config.ConfigError` names any problem)."""
    import yaml

    if not paths.config.is_file() or not paths.args.is_file():
        raise FileNotFoundError(f"{paths.root} is not a run folder (no {paths.config.name})")
    args = yaml.safe_load(paths.args.read_text())
    return parse_config(args["algo"], args["env"], yaml.safe_load(paths.config.read_text()),
                        str(paths.config))


def load_run_agent(paths: RunPaths, checkpoint: int | str | None = None) -> SB3Agent:
    """The final model of a run, its checkpoint at ``checkpoint`` env steps, or with
    ``checkpoint="best"`` the model of its best evaluation during training (its config
    validated first)."""
    config = run_config(paths)
    return run_agent.load_run_agent(paths, checkpoint, config.info.cls)
