"""Open-loop mean actions of a learned policy (paper, Sec. V.B and Table I, "Open-Loop Mean
Actions from Best Learned Policy").

The trained policy is run closed-loop under the training conditions for several episodes from
each ring face (:func:`sb3_mdgps.evaluation.record_mean_actions`, with the harness that runs
policies); the controller then replays, from the same face, the mean over those episodes of
the action at each control step. It ignores every observation except the first one, which
it reads (96-D state, ``observation_mode="state"``) only to find the start face; past the end
of the recording it repeats the sequence from the start.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sb3_mdgps.agents.base import (
    OPEN_LOOP_ENV_KWARGS,
    AgentState,
)
from sb3_mdgps.agents.faces import face_clock


class OpenLoopMeanAgent:
    """Replays a fixed action sequence (T, dU) per start face."""

    def __init__(self, sequences: Mapping[int, np.ndarray]) -> None:
        if not sequences:
            raise ValueError("sequences must hold at least one start face")
        arrays = {int(f): np.asarray(s, dtype=np.float32) for f, s in sequences.items()}
        shapes = {a.shape[1:] for a in arrays.values() if a.ndim == 2 and a.shape[0] > 0}
        if len(shapes) != 1 or any(a.ndim != 2 or a.shape[0] == 0 for a in arrays.values()):
            raise ValueError(
                "every sequence must be a non-empty (T, dU) array with one dU, got shapes "
                f"{ {f: a.shape for f, a in arrays.items()} }"
            )
        self.sequences = arrays
        self.env_kwargs: dict[str, Any] = dict(OPEN_LOOP_ENV_KWARGS)

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        face, step, single = face_clock(observation, state, episode_start)
        missing = sorted(set(face.tolist()) - set(self.sequences))
        if missing:
            raise ValueError(
                f"no recorded sequence for start face(s) {missing}; "
                f"recorded: {sorted(self.sequences)}"
            )
        actions = np.stack(
            [self.sequences[f][s % len(self.sequences[f])] for f, s in zip(face, step, strict=True)]
        )
        return (actions[0] if single else actions), (face, step)

    def save(self, path: str | Path, **metadata: Any) -> tuple[Path, Path]:
        """Write the sequences to ``<path>.npz`` and a description to ``<path>.json``."""
        path = Path(path).with_suffix("")
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path.with_suffix(".npz"), **{f"face_{f}": s for f, s in self.sequences.items()})
        meta = {"kind": "open_loop", "faces": sorted(self.sequences), **metadata}
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
        return path.with_suffix(".npz"), path.with_suffix(".json")

    @classmethod
    def load(cls, path: str | Path) -> OpenLoopMeanAgent:
        """Read sequences written by :meth:`save` (``path`` with or without suffix)."""
        with np.load(Path(path).with_suffix(".npz")) as data:
            return cls({int(k.removeprefix("face_")): data[k] for k in data.files})
