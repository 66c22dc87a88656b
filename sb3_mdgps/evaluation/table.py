"""The agents x scenarios runner of Table I, and its Markdown / CSV / JSON writers.

Every (agent, scenario, trial) is one job. A job builds its agent from an
:class:`~sb3_mdgps.evaluation.agents.AgentSpec` (or takes an agent object given to the
runner, which each worker process receives once) and its env from scratch and runs
:func:`~sb3_mdgps.evaluation.harness.run_trial`, whose seed depends only on (seed, trial), so
the table is the same for any number of worker processes.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import sys
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from sb3_mdgps.evaluation.agents import AgentSpec
from sb3_mdgps.evaluation.harness import DEFAULT_ENV_ID, EvalScenario, run_trial
from sb3_mdgps.evaluation.paper import PAPER_ROWS, paper_value
from sb3_mdgps.evaluation.results import EvalResult, TrialResult


@dataclass(frozen=True)
class Job:
    """One trial of the table, as a worker process receives it (picklable); ``spec`` None:
    the agent object given to the runner under ``name``."""

    spec: AgentSpec | None
    scenario: str | EvalScenario
    trial: int
    seconds: float
    seed: int
    env_id: str
    name: str = ""


#: Agent objects given to :func:`run_table`, by name (set in each worker process once).
_OBJECTS: dict[str, Any] = {}


def _set_objects(objects: Mapping[str, Any]) -> None:
    _OBJECTS.clear()
    _OBJECTS.update(objects)


def _run_job(job: Job) -> TrialResult:
    agent = job.spec.build() if job.spec is not None else _OBJECTS[job.name]
    if "torch" in sys.modules:  # a network agent: one core per worker process
        sys.modules["torch"].set_num_threads(1)
    return run_trial(
        agent,
        job.scenario,
        job.trial,
        seconds=job.seconds,
        seed=job.seed,
        agent_name=job.spec.name if job.spec is not None else job.name,
        env_id=job.env_id,
    )


def _entries(
    agents: Sequence[AgentSpec] | Mapping[str, Any],
) -> tuple[list[tuple[str, AgentSpec | None, tuple[str, ...]]], dict[str, Any]]:
    """(name, spec or None, scenarios skipped) per agent, and the agent objects by name."""
    if not isinstance(agents, Mapping):
        return [(s.name, s, tuple(s.skip)) for s in agents], {}
    entries, objects = [], {}
    for name, agent in agents.items():
        if isinstance(agent, AgentSpec):
            spec = dataclasses.replace(agent, name=name)
            entries.append((name, spec, tuple(spec.skip)))
        else:
            entries.append((name, None, ()))
            objects[name] = agent
    return entries, objects


def _cell_text(cell: EvalResult | None) -> str:
    if cell is None:
        return "n/a"
    if cell.n_diverged:  # a blown-up simulation has no meaningful distance
        return f"diverged ({cell.n_diverged}/{len(cell.trials)} trials)"
    return f"{cell.mean_distance:.2f} ± {cell.std_distance:.2f}"


@dataclass
class Table:
    """Results of agents x scenarios; a missing cell is a scenario the agent skips."""

    agents: list[str]
    scenarios: list[str]
    cells: dict[tuple[str, str], EvalResult]
    config: dict[str, Any] = field(default_factory=dict)

    def merged(self, newer: Table) -> Table:
        """This table with ``newer``'s cells added (replacing any of the same agent and
        scenario); both must come from the same protocol (trials, seconds, seed, env)."""
        keys = ("n_trials", "seconds", "seed", "env_id")
        mine, theirs = ({k: t.config.get(k) for k in keys} for t in (self, newer))
        if mine != theirs:
            raise ValueError(f"cannot merge tables of different protocols: {mine} vs {theirs}")
        agents = self.agents + [a for a in newer.agents if a not in self.agents]
        scenarios = self.scenarios + [s for s in newer.scenarios if s not in self.scenarios]
        config = {**self.config, **newer.config}
        config["commands"] = self.config.get("commands", []) + newer.config.get("commands", [])
        return Table(agents, scenarios, {**self.cells, **newer.cells}, config)

    # --- writers -----------------------------------------------------------------------
    def rows(self, paper: bool = False) -> list[dict[str, Any]]:
        """One flat record per (agent, scenario) cell, in table order."""
        out = []
        for agent in self.agents:
            for scenario in self.scenarios:
                cell = self.cells.get((agent, scenario))
                if cell is None:
                    continue
                row = cell.summary()
                if paper:
                    ref = paper_value(agent, scenario)
                    row["paper_mean"], row["paper_std"] = ref if ref else (None, None)
                out.append(row)
        return out

    def to_markdown(self, paper: bool = False) -> str:
        """Scenarios as rows, agents as columns: "mean ± std" metres (paper's figure beside);
        a cell with a diverged trial says so instead."""
        head = "| scenario | " + " | ".join(self.agents) + " |"
        lines = [head, "|---|" + "---:|" * len(self.agents)]
        for scenario in self.scenarios:
            cells = []
            for agent in self.agents:
                cell = self.cells.get((agent, scenario))
                text = _cell_text(cell)
                ref = paper_value(agent, scenario) if paper else None
                if ref is not None:
                    text += f" (paper {ref[0]:.2f} ± {ref[1]:.2f})"
                cells.append(text)
            label = PAPER_ROWS.get(scenario, scenario)
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def to_csv(self, paper: bool = False) -> str:
        rows = self.rows(paper)
        buf = io.StringIO()
        if rows:
            writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
        return buf.getvalue()

    def to_json(self, paper: bool = False) -> str:
        trials = [t.to_dict() for c in self._ordered_cells() for t in c.trials]
        doc = {
            "config": self.config,
            "agents": self.agents,
            "scenarios": self.scenarios,
            "cells": self.rows(paper),
            "trials": trials,
        }
        return json.dumps(doc, indent=2) + "\n"

    def _ordered_cells(self) -> Iterable[EvalResult]:
        for agent in self.agents:
            for scenario in self.scenarios:
                if (agent, scenario) in self.cells:
                    yield self.cells[(agent, scenario)]

    def save(self, out_dir: str | Path, paper: bool = False, stem: str = "table1") -> list[Path]:
        """Write ``<stem>.md``, ``.csv``, ``.json`` and the COM paths ``<stem>_paths.npz``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for suffix, text in (
            (".md", self.to_markdown(paper)),
            (".csv", self.to_csv(paper)),
            (".json", self.to_json(paper)),
        ):
            path = out / f"{stem}{suffix}"
            path.write_text(text)
            written.append(path)
        paths = {
            f"{t.agent}/{t.scenario}/{t.trial}": t.com_path
            for c in self._ordered_cells()
            for t in c.trials
        }
        np.savez_compressed(out / f"{stem}_paths.npz", **paths)
        written.append(out / f"{stem}_paths.npz")
        return written

    @classmethod
    def load(cls, out_dir: str | Path, stem: str = "table1") -> Table:
        """Read a table written by :meth:`save` (COM paths included)."""
        out = Path(out_dir)
        doc = json.loads((out / f"{stem}.json").read_text())
        with np.load(out / f"{stem}_paths.npz") as npz:
            paths = {k: npz[k] for k in npz.files}
        by_cell: dict[tuple[str, str], list[TrialResult]] = {}
        for d in doc["trials"]:
            d = dict(d, com_path=paths.get(f"{d['agent']}/{d['scenario']}/{d['trial']}"))
            by_cell.setdefault((d["agent"], d["scenario"]), []).append(TrialResult.from_dict(d))
        cells = {k: EvalResult(k[0], k[1], tuple(v)) for k, v in by_cell.items()}
        return cls(doc["agents"], doc["scenarios"], cells, doc.get("config", {}))


def run_table(
    specs: Sequence[AgentSpec] | Mapping[str, Any],
    scenarios: Sequence[str | EvalScenario],
    n_trials: int = 5,
    seconds: float = 60.0,
    seed: int = 0,
    workers: int = 2,
    progress: bool = True,
    env_id: str = DEFAULT_ENV_ID,
) -> Table:
    """Evaluate every agent on every scenario it does not skip, ``workers`` processes wide.

    ``specs``: the agents' specs (:class:`~sb3_mdgps.evaluation.agents.AgentSpec`), or a
    mapping of table names to specs or to agents themselves: anything
    :func:`~sb3_mdgps.evaluation.harness.evaluate` takes, such as ``PPO.load(path)`` (with
    ``workers`` > 1 each worker process receives a pickled copy once).
    """
    if n_trials < 1 or workers < 1:
        raise ValueError(f"n_trials and workers must be >= 1, got {n_trials} and {workers}")
    if isinstance(specs, Mapping):
        names = list(specs)
    else:
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"agent names must be unique, got {names}")
    entries, objects = _entries(specs)
    jobs = [
        Job(spec, scenario, trial, seconds, seed, env_id, name)
        for name, spec, skip in entries
        for scenario in scenarios
        if (scenario if isinstance(scenario, str) else scenario.name) not in skip
        for trial in range(n_trials)
    ]
    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), desc="Table I trials", unit="trial", disable=not progress)
    results: list[TrialResult] = []
    try:
        if workers == 1:
            _set_objects(objects)
            try:
                for job in jobs:
                    results.append(_run_job(job))
                    bar.update()
            finally:
                _set_objects({})
        else:
            # spawn: each worker starts clean (no inherited simulator or torch thread state)
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                     initializer=_set_objects, initargs=(objects,)) as pool:
                for future in as_completed([pool.submit(_run_job, job) for job in jobs]):
                    results.append(future.result())
                    bar.update()
    finally:
        bar.close()
    by_cell: dict[tuple[str, str], list[TrialResult]] = {}
    for r in sorted(results, key=lambda r: r.trial):
        by_cell.setdefault((r.agent, r.scenario), []).append(r)
    cells = {k: EvalResult(k[0], k[1], tuple(v)) for k, v in by_cell.items()}
    scenario_names = [s if isinstance(s, str) else s.name for s in scenarios]
    config = {"n_trials": n_trials, "seconds": seconds, "seed": seed, "env_id": env_id}
    return Table(names, scenario_names, cells, config)
