"""The default safe-action set: built on first use and cached outside the repository.

The cache directory is ``$SB3_MDGPS_CACHE`` if set, else ``~/.cache/sb3_mdgps``.  A cached
set is named by a hash of everything it depends on (the model parameters, the tension limit,
the seed and the size), so changing any of them builds a new set instead of reusing an old one;
a cached file that fails its checks is refused, never silently used or overwritten.

Projectors on cached sets are shared: :func:`load_default_projector` returns one read-only
projector per set file and settings, so the many envs of one process pay its index build
(about 2 s at the default size) once.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

from envs.superball.params import NORMAL, SuperBallParams
from envs.superball.safety.builder import build_safe_set
from envs.superball.safety.check import TensionCheck
from envs.superball.safety.projector import SafeActionProjector
from envs.superball.safety.safe_set import SafeSet, load_safe_set, model_params

#: Safe settings in the default set (the paper used about 10^8; this builds in minutes).
DEFAULT_SIZE = 100_000
DEFAULT_SEED = 0
CACHE_ENV_VAR = "SB3_MDGPS_CACHE"
#: Distinct (set file, settings) projectors kept alive per process.
_SHARED_PROJECTORS = 8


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
    check_tensions: bool = True,
) -> SafeActionProjector:
    """Projector on the default set for ``params`` (limit ``params.safe_tension_limit``).

    With ``check_tensions`` (the default) safe commands pass through untouched
    (:class:`~envs.superball.safety.check.TensionCheck`).  The projector is shared: the same object
    comes back for the same set file (path and modification time) and settings.
    """
    if method not in ("ivf", "exact"):
        raise ValueError(f"method must be 'ivf' or 'exact', got {method!r}")
    limit = params.safe_tension_limit if tension_limit is None else float(tension_limit)
    path = default_set_path(params, size, seed, limit, cache_dir)
    if not path.is_file():
        load_default_safe_set(params, size=size, seed=seed, tension_limit=limit,
                              cache_dir=cache_dir, progress=progress)
    stat = path.stat()
    # Only the model's parameters matter, so robots that share a set share its projector.
    model_key = tuple(sorted(model_params(params).items()))
    return _shared_projector(str(path.resolve()), stat.st_mtime_ns, stat.st_size, model_key,
                             limit, int(seed), method, bool(check_tensions))


@functools.lru_cache(maxsize=_SHARED_PROJECTORS)
def _shared_projector(
    path: str,
    mtime_ns: int,
    nbytes: int,
    model_key: tuple[tuple[str, float], ...],
    tension_limit: float,
    seed: int,
    method: str,
    check_tensions: bool,
) -> SafeActionProjector:
    # The file's time stamp and size are in the key so that a replaced file is read (and
    # checked) again rather than served from memory.
    params = SuperBallParams().replace(**dict(model_key))
    safe = load_safe_set(path, params, tension_limit)
    check = TensionCheck(params, tension_limit=tension_limit) if check_tensions else None
    return SafeActionProjector(safe.actions, check=check, method=method, seed=seed)
