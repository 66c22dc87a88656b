"""Evaluate a run's model on the shared harness (``python -m sb3_mdgps.zoo evaluate``)."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from sb3_mdgps.evaluation import EvalResult, evaluate
from sb3_mdgps.evaluation.harness import check_budget
from sb3_mdgps.zoo.agent import load_run_agent
from sb3_mdgps.zoo.config import ConfigError
from sb3_mdgps.zoo.environment import check_env_id
from sb3_mdgps.zoo.runs import find_run, write_text
from sb3_mdgps.zoo.train import eval_scenario


def evaluate_run(
    log_folder: str | Path,
    algo: str,
    env_id: str,
    exp_id: int = 0,
    checkpoint: int | str | None = None,
    scenario: str | None = None,
    n_trials: int = 5,
    seconds: float = 60.0,
    seed: int = 0,
    out: str | Path | None = None,
) -> EvalResult:
    """Harness evaluation of run ``exp_id`` (0: latest): its final model, a checkpoint, or
    (``checkpoint="best"``) its best model.

    With ``out``, the trials are written to that JSON file (with the run and model used).
    """
    try:
        check_budget(n_trials, seconds)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    check_env_id(env_id)
    paths = find_run(log_folder, algo, env_id, exp_id)
    scen = eval_scenario(env_id, scenario)
    agent = load_run_agent(paths, checkpoint)
    name = f"{algo}/{paths.root.name}"
    result = evaluate(agent, scen, n_trials=n_trials, seconds=seconds, seed=seed,
                      agent_name=name, env_id=env_id)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        record = {
            "run": str(paths.root),
            "model": ("final" if checkpoint is None else "best" if checkpoint == "best"
                      else f"checkpoint {checkpoint}"),
            "env_kwargs": agent.env_kwargs,
            "args": yaml.safe_load(paths.args.read_text()),
            "scenario": scen.name,
            "mean_distance": result.mean_distance,
            "std_distance": result.std_distance,
            "trials": [t.to_dict() for t in result.trials],
        }
        write_text(out, json.dumps(record, indent=2) + "\n")
    return result
