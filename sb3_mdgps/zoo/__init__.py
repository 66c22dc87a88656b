"""An rl-baselines3-zoo style runner for MDGPS, PPO and SAC, and the MDGPS-vs-PPO benchmark.

``python -m sb3_mdgps.zoo train --algo mdgps --env SuperBall-v0`` (see :mod:`.cli`).
"""

from sb3_mdgps.zoo.config import ConfigError, RunConfig, build_config, parse_config
from sb3_mdgps.zoo.runs import RunPaths, find_run
from sb3_mdgps.zoo.train import TrainOptions, resume, train

__all__ = [
    "ConfigError",
    "RunConfig",
    "build_config",
    "parse_config",
    "RunPaths",
    "find_run",
    "TrainOptions",
    "train",
    "resume",
]
