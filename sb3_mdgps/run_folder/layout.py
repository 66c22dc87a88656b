"""The run folder layout of rl-baselines3-zoo, as the runner writes it and everyone reads it.

::

    LOGDIR/<algo>/<env>_<n>/
        <env>.zip                          final model
        <env>/config.yml, args.yml         hyperparameters and runner options of the run
        <env>/vecnormalize.pkl             VecNormalize statistics (only with normalize)
        rl_model_<steps>_steps.zip         checkpoints (SB3's CheckpointCallback names),
        rl_model_replay_buffer_<steps>_steps.pkl, rl_model_vecnormalize_<steps>_steps.pkl
        <rank>.monitor.csv                 episodes of each training env
        evaluations.npz                    harness evaluations during training
        best_model.zip                     the model of the best evaluation (mean distance),
        best_model_vecnormalize.pkl        and its VecNormalize statistics (with normalize)
        tensorboard/                       TensorBoard events (and progress.csv)

``<n>`` counts up from 1 per (algo, env) in LOGDIR.
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

CHECKPOINT_PREFIX = "rl_model"
_CHECKPOINT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def model_file_problem(path: Path) -> str | None:
    """Why ``path`` is not a complete SB3 model zip (None if it is): missing, empty, cut
    short (no central directory), without SB3's ``data`` entry, or with a corrupt member."""
    path = Path(path)
    if not path.is_file():
        return "it does not exist"
    if path.stat().st_size == 0:
        return "it is empty (0 bytes)"
    try:
        with zipfile.ZipFile(path) as archive:
            if "data" not in archive.namelist():
                return "it has no 'data' entry"
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError) as exc:
        return f"it is not a complete zip file ({exc})"
    return None if bad is None else f"its member {bad!r} is corrupt"


def env_folder_name(env_id: str) -> str:
    """Folder-safe name of an env id (``"module:Env-v0"`` -> ``"Env-v0"``)."""
    name = env_id.rpartition(":")[2]
    if not name or "/" in name or name in (".", ".."):
        raise ValueError(f"env id {env_id!r} cannot name a run folder")
    return name


@dataclass(frozen=True)
class RunPaths:
    """Paths of one run folder."""

    root: Path
    env_id: str

    @property
    def name(self) -> str:
        return env_folder_name(self.env_id)

    @property
    def params_dir(self) -> Path:
        return self.root / self.name

    @property
    def config(self) -> Path:
        return self.params_dir / "config.yml"

    @property
    def args(self) -> Path:
        return self.params_dir / "args.yml"

    @property
    def vecnormalize(self) -> Path:
        return self.params_dir / "vecnormalize.pkl"

    @property
    def model(self) -> Path:
        return self.root / f"{self.name}.zip"

    @property
    def evaluations(self) -> Path:
        return self.root / "evaluations.npz"

    @property
    def best_model(self) -> Path:
        return self.root / "best_model.zip"

    @property
    def best_vecnormalize(self) -> Path:
        return self.root / "best_model_vecnormalize.pkl"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tensorboard"

    def monitor(self, rank: int) -> Path:
        """Monitor file stem of env ``rank`` (SB3's Monitor appends ``.monitor.csv``)."""
        return self.root / str(rank)

    def checkpoint(self, steps: int, kind: str = "", ext: str = "zip") -> Path:
        """``kind``: "" (model), "replay_buffer_" or "vecnormalize_" (SB3's names)."""
        return self.root / f"{CHECKPOINT_PREFIX}_{kind}{steps}_steps.{ext}"

    def checkpoints(self) -> list[int]:
        """Steps of every saved model checkpoint, ascending."""
        if not self.root.is_dir():
            return []
        matches = (_CHECKPOINT_RE.match(p.name) for p in self.root.iterdir())
        return sorted(int(m.group(1)) for m in matches if m)


def run_ids(log_folder: str | Path, algo: str, env_id: str) -> list[int]:
    """Ids ``n`` of the existing runs ``LOGDIR/<algo>/<env>_<n>``, ascending."""
    base = Path(log_folder) / algo
    prefix = env_folder_name(env_id) + "_"
    if not base.is_dir():
        return []
    ids = []
    for p in base.iterdir():
        suffix = p.name[len(prefix):]
        if p.is_dir() and p.name.startswith(prefix) and suffix.isdigit():
            ids.append(int(suffix))
    return sorted(ids)


def run_paths(log_folder: str | Path, algo: str, env_id: str, exp_id: int) -> RunPaths:
    """Paths of run ``exp_id`` (which may not exist yet)."""
    return RunPaths(Path(log_folder) / algo / f"{env_folder_name(env_id)}_{exp_id}", env_id)


def find_run(log_folder: str | Path, algo: str, env_id: str, exp_id: int = 0) -> RunPaths:
    """An existing run: ``exp_id`` > 0 picks it, 0 the latest; a clear error if none."""
    ids = run_ids(log_folder, algo, env_id)
    if exp_id == 0:
        if not ids:
            where = Path(log_folder) / algo
            raise FileNotFoundError(f"no runs of {algo} on {env_id} in {where}")
        exp_id = ids[-1]
    paths = run_paths(log_folder, algo, env_id, exp_id)
    if not paths.root.is_dir():
        raise FileNotFoundError(f"run folder {paths.root} does not exist")
    return paths
