"""The safe-action set on disk: actions, their largest tensions, parameters and a checksum.

A set is an ``.npz`` archive holding

* ``actions``: (N, 12) float32, normalised actions (:mod:`envs.superball.actions`) whose
  equilibrium tensions all stay below the limit;
* ``max_tensions``: (N,) float32, the largest of the 24 tensions of each action (N);
* ``meta``: a JSON string with the format version, the robot parameters the tensions depend
  on, the tension limit, the seed, the candidate count, whether the build is complete, and the
  SHA-256 checksum of all of the above.

:func:`load_safe_set` refuses, with :class:`SafeSetError`, anything it cannot trust: an
unreadable or truncated file, a checksum mismatch, or parameters other than the expected ones.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envs.superball.geometry import N_ACTUATED
from envs.superball.params import SuperBallParams

#: 2: tensions between the cables' surface anchors (version 1 modelled them on the rod axis).
FORMAT_VERSION = 2

#: The parameters the static tensions (and the action mapping) depend on: the rods and the
#: anchors on their surface, the cables, the passive rest length (set by the pretension, see
#: ``SuperBallParams.passive_rest_length``) and the motor range.  Mass, friction, damping and
#: motor speed do not enter, so e.g. the heavy robot shares the normal robot's set.  All are
#: fields of :class:`SuperBallParams`, so a set's parameters rebuild the robot it was made for.
MODEL_PARAMS: tuple[str, ...] = (
    "rod_length",
    "rod_radius",
    "passive_stiffness",
    "actuated_stiffness",
    "passive_pretension",
    "spool_rest_length",
    "spool_length_per_rad",
    "motor_min_angle",
    "motor_max_angle",
)


class SafeSetError(ValueError):
    """A safe-action set file is corrupt, incomplete or built for other parameters."""


@dataclass(frozen=True)
class SafeSet:
    """Safe actions with their largest tensions and build metadata (see module doc)."""

    actions: np.ndarray  #: (N, 12) float32
    max_tensions: np.ndarray  #: (N,) float32, N
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def tension_limit(self) -> float:
        return float(self.meta["tension_limit"])


def model_params(params: SuperBallParams) -> dict[str, float]:
    """The subset of ``params`` recorded in (and checked against) a set's metadata."""
    return {name: float(getattr(params, name)) for name in MODEL_PARAMS}


def make_meta(
    params: SuperBallParams, tension_limit: float, seed: int, **extra: Any
) -> dict[str, Any]:
    """Metadata of a set built for ``params`` below ``tension_limit`` (N) from ``seed``."""
    return {
        "format_version": FORMAT_VERSION,
        "params": model_params(params),
        "tension_limit": float(tension_limit),
        "seed": int(seed),
        **extra,
    }


def _checksum(actions: np.ndarray, max_tensions: np.ndarray, meta: dict[str, Any]) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(actions, dtype=np.float32).tobytes())
    h.update(np.ascontiguousarray(max_tensions, dtype=np.float32).tobytes())
    body = {k: v for k, v in meta.items() if k != "checksum"}
    h.update(json.dumps(body, sort_keys=True).encode())
    return h.hexdigest()


def save_safe_set(path: str | os.PathLike, safe_set: SafeSet) -> Path:
    """Write ``safe_set`` to ``path`` atomically (a crash never leaves a half-written file)."""
    path = Path(path)
    actions = np.ascontiguousarray(safe_set.actions, dtype=np.float32)
    max_tensions = np.ascontiguousarray(safe_set.max_tensions, dtype=np.float32)
    meta = dict(safe_set.meta)
    meta["size"] = int(actions.shape[0])
    meta["checksum"] = _checksum(actions, max_tensions, meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        np.savez(f, actions=actions, max_tensions=max_tensions, meta=np.array(json.dumps(meta)))
    os.replace(tmp, path)
    return path


def load_safe_set(
    path: str | os.PathLike,
    params: SuperBallParams | None = None,
    tension_limit: float | None = None,
    *,
    require_complete: bool = True,
) -> SafeSet:
    """Read and verify a set.

    :param params: if given, the set must have been built for these parameters
        (:data:`MODEL_PARAMS`); ``tension_limit`` defaults to ``params.safe_tension_limit``.
    :param require_complete: refuse a partial (interrupted) build.
    :raises FileNotFoundError: no file at ``path``.
    :raises SafeSetError: the file is corrupt, fails its checksum, is incomplete, or was
        built for other parameters or another limit.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no safe-action set at {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            actions = np.array(data["actions"])
            max_tensions = np.array(data["max_tensions"])
            meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        raise SafeSetError(f"{path} is corrupt or not a safe-action set ({err})") from err
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise SafeSetError(
            f"{path} has format version {version!r}, expected {FORMAT_VERSION}; rebuild it"
        )
    if (actions.dtype != np.float32 or actions.ndim != 2 or actions.shape[1] != N_ACTUATED
            or max_tensions.shape != (actions.shape[0],)):
        raise SafeSetError(
            f"{path} has malformed arrays: actions {actions.dtype}{actions.shape}, "
            f"max_tensions {max_tensions.dtype}{max_tensions.shape}"
        )
    expected_sum = _checksum(actions, max_tensions, meta)
    if meta.get("checksum") != expected_sum:
        raise SafeSetError(f"{path} fails its checksum (corrupt or edited); rebuild it")
    limit = meta.get("tension_limit")
    if not isinstance(limit, float) or (len(max_tensions) and max_tensions.max() >= limit):
        raise SafeSetError(f"{path} holds settings at or above its tension limit {limit!r}")
    if require_complete and not meta.get("complete", False):
        raise SafeSetError(f"{path} is an interrupted build; resume it with the builder")
    if params is not None:
        check_matches(meta, params, tension_limit, source=str(path))
    return SafeSet(actions, max_tensions, meta)


def check_matches(
    meta: dict[str, Any],
    params: SuperBallParams,
    tension_limit: float | None = None,
    *,
    source: str = "safe-action set",
) -> None:
    """Raise :class:`SafeSetError` naming every field in which ``meta`` differs from
    ``params`` / ``tension_limit`` (default ``params.safe_tension_limit``)."""
    limit = params.safe_tension_limit if tension_limit is None else float(tension_limit)
    stored = meta.get("params", {})
    wanted = model_params(params)
    diffs = [f"{k}: file {stored.get(k)!r}, expected {v!r}" for k, v in wanted.items()
             if stored.get(k) != v]
    if meta.get("tension_limit") != limit:
        diffs.append(f"tension_limit: file {meta.get('tension_limit')!r}, expected {limit!r}")
    if diffs:
        raise SafeSetError(f"{source} was built for other parameters: " + "; ".join(diffs))
