"""The run folder layout of rl-baselines3-zoo.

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

import csv
import io
import os
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CHECKPOINT_PREFIX = "rl_model"
_CHECKPOINT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def write_then_rename(path: Path, write: Callable[[Path], Any]) -> None:
    """Write ``path`` through a temporary file beside it (same suffix, which SB3's ``save``
    keeps) renamed into place: a crash while writing leaves the previous file (or none)
    whole, never half a file.  Every file of a run is written this way."""
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    write(tmp)
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    """:func:`write_then_rename` of a text file."""
    write_then_rename(path, lambda tmp: tmp.write_text(text))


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


def create_run(log_folder: str | Path, algo: str, env_id: str) -> RunPaths:
    """Create the next run folder (and its params folder); safe against concurrent runs."""
    while True:
        ids = run_ids(log_folder, algo, env_id)
        paths = run_paths(log_folder, algo, env_id, (ids[-1] if ids else 0) + 1)
        paths.root.parent.mkdir(parents=True, exist_ok=True)
        try:
            paths.root.mkdir()
        except FileExistsError:
            continue  # another process took this id
        paths.params_dir.mkdir()
        return paths


def _monitor_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """The comment and column-name lines of a Monitor CSV and its complete rows (a row cut
    short by a kill while it was appended is dropped)."""
    lines = path.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if ln and not ln.startswith("#")]
    if not body:
        return head, []
    head.append(body[0])
    rows = []
    for record in csv.DictReader(body):
        try:
            [float(record[key]) for key in ("r", "l", "t")]
        except (TypeError, ValueError):
            continue
        rows.append(record)
    return head, rows


def truncate_monitor(path: Path, env_steps: int) -> int:
    """Cut a Monitor CSV back to the episodes that ended within its env's first
    ``env_steps`` steps (a resumed run replays the steps after its checkpoint); returns the
    number of episodes kept."""
    head, rows = _monitor_rows(path)
    kept, total = [], 0
    for record in rows:
        total += int(float(record["l"]))
        if total > env_steps:
            break
        kept.append(record)
    out = io.StringIO()
    out.write("\n".join(head) + "\n")
    if head and not head[-1].startswith("#"):
        writer = csv.DictWriter(out, fieldnames=next(csv.reader([head[-1]])),
                                lineterminator="\n")
        writer.writerows(kept)
    write_text(path, out.getvalue())
    return len(kept)


def monitor_episodes(paths: RunPaths) -> dict[str, np.ndarray]:
    """Episodes of every ``*.monitor.csv`` of a run (without pandas): ``r`` return, ``l``
    length (steps), ``t`` seconds since that file's Monitor started, ``rank``."""
    rows: dict[str, list[float]] = {"r": [], "l": [], "t": [], "rank": []}
    for path in sorted(paths.root.glob("*.monitor.csv")):
        rank = int(path.name.split(".")[0]) if path.name.split(".")[0].isdigit() else -1
        for record in _monitor_rows(path)[1]:
            for key in ("r", "l", "t"):
                rows[key].append(float(record[key]))
            rows["rank"].append(rank)
    out = {k: np.asarray(v) for k, v in rows.items()}
    out["l"] = out["l"].astype(np.int64)
    return out
