"""sb3-mdgps: MDGPS with sequential local policies for stable-baselines3."""

from typing import Any

import envs  # noqa: F401  (registers SuperBall-v0 and the toy environments)

__version__ = "0.1.0"
__all__ = ["MDGPS"]


def __getattr__(name: str) -> Any:
    # `from sb3_mdgps import MDGPS` without importing torch for every sb3_mdgps.* user.
    if name == "MDGPS":
        from sb3_mdgps.mdgps import MDGPS

        return MDGPS
    raise AttributeError(f"module 'sb3_mdgps' has no attribute {name!r}")
