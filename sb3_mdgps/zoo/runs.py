"""The runner's writing of a run folder: files written whole (a temporary name renamed into
place), the next run folder created, the Monitor files cut back on a resume.

The layout itself (:class:`RunPaths`, finding a run) is :mod:`sb3_mdgps.run_folder.layout`, which
the harness and the Table I runner read as well; its names are re-exported here.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sb3_mdgps.run_folder.layout import (
    CHECKPOINT_PREFIX,
    RunPaths,
    env_folder_name,
    find_run,
    model_file_problem,
    run_ids,
    run_paths,
)

__all__ = [
    "CHECKPOINT_PREFIX",
    "RunPaths",
    "create_run",
    "env_folder_name",
    "find_run",
    "model_file_problem",
    "monitor_episodes",
    "monitor_t_start",
    "monotone_times",
    "run_ids",
    "run_paths",
    "truncate_monitor",
    "write_text",
    "write_then_rename",
]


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


def monitor_t_start(path: Path) -> float | None:
    """The ``t_start`` (Unix time) in a Monitor CSV's JSON header, None without one."""
    comments = [line for line in _monitor_rows(path)[0] if line.startswith("#")]
    if not comments:
        return None
    try:
        value = json.loads(comments[0][1:]).get("t_start")
    except (ValueError, AttributeError):
        return None
    return None if value is None else float(value)


def monotone_times(t: Any) -> np.ndarray:
    """A Monitor file's episode end times (``t``, in file order), made non-decreasing: a run
    resumed before its monitors kept their first start restarted ``t`` near 0, so from each
    drop on the times are shifted by the time reached before it.  Times that never drop are
    returned unchanged."""
    t = np.asarray(t, dtype=float)
    out = t.copy()
    offset = 0.0
    for i in range(1, len(t)):
        if t[i] < t[i - 1]:
            offset = out[i - 1]
        out[i] = t[i] + offset
    return out


def monitor_episodes(paths: RunPaths) -> dict[str, np.ndarray]:
    """Episodes of every ``*.monitor.csv`` of a run (without pandas): ``r`` return, ``l``
    length (steps), ``t`` seconds since that file's Monitor first started (made monotone
    across resumes, :func:`monotone_times`), ``rank``."""
    rows: dict[str, list[float]] = {"r": [], "l": [], "t": [], "rank": []}
    for path in sorted(paths.root.glob("*.monitor.csv")):
        rank = int(path.name.split(".")[0]) if path.name.split(".")[0].isdigit() else -1
        records = _monitor_rows(path)[1]
        for record in records:
            for key in ("r", "l"):
                rows[key].append(float(record[key]))
            rows["rank"].append(rank)
        rows["t"] += list(monotone_times([float(r["t"]) for r in records]))
    out = {k: np.asarray(v) for k, v in rows.items()}
    out["l"] = out["l"].astype(np.int64)
    return out
