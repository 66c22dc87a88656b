"""sb3-mdgps: MDGPS with sequential local policies for stable-baselines3."""

import envs  # noqa: F401  (registers SuperBall-v0 and the toy environments)

__version__ = "0.1.0"
