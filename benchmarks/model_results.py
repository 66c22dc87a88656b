"""The results file of the benchmarks that measure one MDGPS checkpoint at a time: a JSON list
of runs, one entry per ``"model"`` label, so measuring a checkpoint again replaces its entry."""

from __future__ import annotations

import json
from pathlib import Path


def record_model_run(out: str | Path, result: dict) -> None:
    """Write ``result`` into the list at ``out``, replacing the entry with its ``"model"``."""
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    runs = json.loads(path.read_text()) if path.exists() else []
    runs = [r for r in runs if r.get("model") != result["model"]] + [result]
    path.write_text(json.dumps(runs, indent=2) + "\n")
