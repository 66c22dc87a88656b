"""Export a run's policy for the Table I runner (``python -m sb3_mdgps.zoo export``).

A run folder holds full checkpoints (for MDGPS: local controllers, dynamics priors, hundreds
of MB); the harness needs only the policy and its observation normaliser.  The export is
``<out>.zip`` (SB3's ``policy.save``), ``<out>_vecnormalize.pkl`` when the run normalised its
observations, and ``<out>.json`` naming the algorithm, env options and source, which
:func:`sb3_mdgps.evaluation.agents.discover_specs` reads as an agent of kind ``policy``.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from sb3_mdgps.agents.sb3 import save_policy_agent
from sb3_mdgps.zoo.agent import load_run_agent, model_files
from sb3_mdgps.zoo.runs import find_run


def export_run_policy(
    log_folder: str | Path,
    algo: str,
    env_id: str,
    out: str | Path,
    exp_id: int = 0,
    checkpoint: int | str | None = None,
) -> Path:
    """Write the policy of run ``exp_id`` (its final model, a checkpoint or ``"best"``) to
    ``out``; returns the ``.json`` path."""
    paths = find_run(log_folder, algo, env_id, exp_id)
    agent = load_run_agent(paths, checkpoint)
    _, norm_file = model_files(paths, checkpoint)
    args = yaml.safe_load(paths.args.read_text())
    model = "final" if checkpoint is None else str(checkpoint)
    normalizer_file = norm_file if agent.obs_normalizer is not None else None
    _, meta = save_policy_agent(agent, algo, out, normalizer_file, env_id=env_id,
                                run=paths.root.name,
                                model=model, seed=args.get("seed"),
                                num_timesteps=int(getattr(agent.model, "num_timesteps", 0)))
    return meta
