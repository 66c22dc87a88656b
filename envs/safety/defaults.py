"""The default safe-action set: built on first use and cached outside the repository.

The cache directory is ``$SB3_MDGPS_CACHE`` if set, else ``~/.cache/sb3_mdgps``.  A cached
set is named by a hash of everything it depends on (the model parameters, the tension limit,
the seed and the size), so changing any of them builds a new set instead of reusing an old one;
a cached file that fails its checks is refused, never silently used or overwritten.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from envs.safety.builder import build_safe_set
from envs.safety.projector import SafeActionProjector
from envs.safety.safe_set import SafeSet, load_safe_set, model_params
from envs.superball.params import NORMAL, SuperBallParams

#: Safe settings in the default set (the paper used about 10^8; this builds in minutes).
DEFAULT_SIZE = 100_000
DEFAULT_SEED = 0
CACHE_ENV_VAR = "SB3_MDGPS_CACHE"


def default_cache_dir() -> Path:
    """``$SB3_MDGPS_CACHE`` or ``~/.cache/sb3_mdgps``."""
    env = os.environ.get(CACHE_ENV_VAR)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "sb3_mdgps"


def default_set_path(
    params: SuperBallParams = NORMAL,
    size: int = DEFAULT_SIZE,
    seed: int = DEFAULT_SEED,
    tension_limit: float | None = None,
    cache_dir: str | os.PathLike | None = None,
) -> Path:
    """Cache path of the set for these settings."""
    limit = params.safe_tension_limit if tension_limit is None else float(tension_limit)
    key = json.dumps({"params": model_params(params), "limit": limit, "seed": int(seed),
                      "size": int(size)}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return root / f"safe_set_{size}_{digest}.npz"


def load_default_safe_set(
    params: SuperBallParams = NORMAL,
    *,
    size: int = DEFAULT_SIZE,
    seed: int = DEFAULT_SEED,
    tension_limit: float | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> SafeSet:
    """The cached set for these settings, built (resumably) if it is not there yet."""
    path = default_set_path(params, size, seed, tension_limit, cache_dir)
    if path.is_file():
        return load_safe_set(path, params, tension_limit)
    return build_safe_set(params, size, tension_limit=tension_limit, seed=seed, out=path,
                          progress=progress)


def load_default_projector(
    params: SuperBallParams = NORMAL,
    *,
    size: int = DEFAULT_SIZE,
    seed: int = DEFAULT_SEED,
    tension_limit: float | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
    method: str = "ivf",
) -> SafeActionProjector:
    """Projector on the default set for ``params`` (limit ``params.safe_tension_limit``)."""
    safe = load_default_safe_set(params, size=size, seed=seed, tension_limit=tension_limit,
                                 cache_dir=cache_dir, progress=progress)
    return SafeActionProjector(safe.actions, method=method, seed=seed)
