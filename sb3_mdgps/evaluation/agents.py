"""Agents of the table as plain, picklable descriptions that each worker process builds.

A models directory holds one ``<name>.json`` per saved agent::

    {"kind": "sb3", "algo": "ppo", "env_kwargs": {...}}      # with <name>.zip beside it
    {"kind": "open_loop"}                                     # with <name>.npz beside it

(``algo`` may be ``"mdgps"`` for this package's saved global policies). The built-in
baselines ``hand_engineered`` and ``do_nothing`` need no files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_mdgps.baselines.base import Agent, DoNothingAgent
from sb3_mdgps.baselines.hand_engineered import PunctuatedRollingAgent
from sb3_mdgps.baselines.open_loop import OpenLoopMeanAgent
from sb3_mdgps.baselines.sb3 import load_sb3_agent

#: Scenarios that vary only the sensor noise; open-loop agents have no input to perturb, so the
#: paper reports N/A for them (Table I).
NOISE_SCENARIOS = ("noise_0", "noise_20")

KINDS = ("hand_engineered", "do_nothing", "open_loop", "sb3")


@dataclass(frozen=True)
class AgentSpec:
    """How to build one agent: its table name, kind, file (if any) and scenarios it skips."""

    name: str
    kind: str
    path: str | None = None
    skip: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown agent kind {self.kind!r}; valid kinds: {', '.join(KINDS)}")
        if self.kind in ("open_loop", "sb3") and self.path is None:
            raise ValueError(f"agent {self.name!r} of kind {self.kind!r} needs a path")

    def build(self) -> Agent:
        if self.kind == "hand_engineered":
            return PunctuatedRollingAgent()
        if self.kind == "do_nothing":
            return DoNothingAgent()
        if self.kind == "open_loop":
            return OpenLoopMeanAgent.load(Path(self.path).with_suffix(".npz"))
        return load_sb3_agent(self.path)


def builtin_specs() -> list[AgentSpec]:
    """The baselines that need no saved model."""
    return [
        AgentSpec("hand_engineered", "hand_engineered", skip=NOISE_SCENARIOS),
        AgentSpec("do_nothing", "do_nothing", skip=NOISE_SCENARIOS),
    ]


def discover_specs(models_dir: str | Path) -> list[AgentSpec]:
    """Every saved agent described by a ``*.json`` in ``models_dir`` (sorted by name)."""
    models_dir = Path(models_dir)
    if not models_dir.is_dir():
        raise FileNotFoundError(f"models directory {models_dir} does not exist")
    specs = []
    for meta_path in sorted(models_dir.glob("*.json")):
        meta: dict[str, Any] = json.loads(meta_path.read_text())
        kind = meta.get("kind")
        skip = NOISE_SCENARIOS if kind == "open_loop" else ()
        specs.append(AgentSpec(meta_path.stem, kind, str(meta_path.with_suffix("")), skip))
    return specs
