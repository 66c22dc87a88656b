"""Agents of the table as plain, picklable descriptions that each worker process builds.

A models directory holds one ``<name>.json`` per saved agent::

    {"kind": "sb3", "algo": "ppo", "env_kwargs": {...}}      # with <name>.zip beside it
    {"kind": "open_loop"}                                     # with <name>.npz beside it
    {"kind": "zoo", "run": "logs/ppo/SuperBall-v0_1"}         # a run of sb3_mdgps.zoo
    {"kind": "policy", "algo": "mdgps", "policy": "MlpPolicy", ...}  # zoo export: the policy

(``algo`` may be ``"mdgps"`` for this package's saved global policies; a zoo entry may add
``"env_id"`` and ``"checkpoint"`` (env steps, or ``"best"``: the run's best_model.zip), and a
relative ``"run"`` is taken from the models directory). The built-in baselines
``hand_engineered`` and ``do_nothing`` need no files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_mdgps.agents.base import Agent, DoNothingAgent
from sb3_mdgps.agents.hand_engineered import PunctuatedRollingAgent
from sb3_mdgps.agents.open_loop import OpenLoopMeanAgent
from sb3_mdgps.agents.sb3 import load_policy_agent, load_sb3_agent
from sb3_mdgps.run_folder import RunPaths, load_run_agent

#: Scenarios that vary only the sensor noise; open-loop agents have no input to perturb, so the
#: paper reports N/A for them (Table I).
NOISE_SCENARIOS = ("noise_0", "noise_20")

KINDS = ("hand_engineered", "do_nothing", "open_loop", "sb3", "zoo", "policy")


@dataclass(frozen=True)
class AgentSpec:
    """How to build one agent: its table name, kind, file or run folder (if any), scenarios
    it skips, and for zoo runs the env id and checkpoint (None: the final model; a step count;
    "best": the run's best_model.zip)."""

    name: str
    kind: str
    path: str | None = None
    skip: tuple[str, ...] = field(default=())
    env_id: str = "SuperBall-v0"
    checkpoint: int | str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown agent kind {self.kind!r}; valid kinds: {', '.join(KINDS)}")
        if self.kind in ("open_loop", "sb3", "zoo", "policy") and self.path is None:
            raise ValueError(f"agent {self.name!r} of kind {self.kind!r} needs a path")

    def build(self) -> Agent:
        if self.kind == "hand_engineered":
            return PunctuatedRollingAgent()
        if self.kind == "do_nothing":
            return DoNothingAgent()
        if self.kind == "open_loop":
            return OpenLoopMeanAgent.load(Path(self.path).with_suffix(".npz"))
        if self.kind == "zoo":
            return load_run_agent(RunPaths(Path(self.path), self.env_id), self.checkpoint)
        if self.kind == "policy":
            return load_policy_agent(self.path)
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
        if kind == "zoo":
            if "run" not in meta:
                raise ValueError(f"{meta_path}: a zoo entry needs \"run\" (the run folder)")
            spec = AgentSpec(
                meta_path.stem,
                kind,
                str(models_dir / meta["run"]),  # an absolute "run" stays as it is
                env_id=meta.get("env_id", "SuperBall-v0"),
                checkpoint=meta.get("checkpoint"),
            )
        else:
            spec = AgentSpec(meta_path.stem, kind, str(meta_path.with_suffix("")), skip)
        specs.append(spec)
    return specs


def specs_by_name(names: list[str], models_dir: str | Path) -> dict[str, AgentSpec]:
    """The agents ``names`` among the built-in baselines and those of ``models_dir``; a name
    that is neither is a :class:`ValueError` listing the available ones."""
    specs = {s.name: s for s in [*discover_specs(models_dir), *builtin_specs()]}
    unknown = [n for n in names if n not in specs]
    if unknown:
        raise ValueError(f"unknown agents {unknown}; available: {sorted(specs)}")
    return {n: specs[n] for n in names}
