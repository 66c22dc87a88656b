"""Kinematic safety constraint of SUPERball (paper, Section IV.A).

A database of motor settings whose gravity-free equilibrium cable tensions all stay below a
limit, a check of a commanded action's tensions, and a projector that passes a safe command
through and replaces an unsafe one by its nearest (L1) safe setting.
"""

from envs.superball.safety.builder import build_safe_set
from envs.superball.safety.check import TensionCheck
from envs.superball.safety.defaults import (
    DEFAULT_SIZE,
    default_cache_dir,
    load_default_projector,
    load_default_safe_set,
)
from envs.superball.safety.projector import SafeActionProjector
from envs.superball.safety.safe_set import SafeSet, SafeSetError, load_safe_set, save_safe_set
from envs.superball.safety.tension_model import Equilibrium, TensionModel

__all__ = [
    "DEFAULT_SIZE",
    "Equilibrium",
    "SafeActionProjector",
    "SafeSet",
    "SafeSetError",
    "TensionCheck",
    "TensionModel",
    "build_safe_set",
    "default_cache_dir",
    "load_default_projector",
    "load_default_safe_set",
    "load_safe_set",
    "save_safe_set",
]
