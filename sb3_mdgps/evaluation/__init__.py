"""The shared evaluation harness and the paper's Table I runner.

The harness runs agents (:mod:`sb3_mdgps.agents`, or any object with stable-baselines3's
``predict``) on the environments and records the open-loop mean actions of a policy; the Table
I runner evaluates agents described in a models directory, saved models and run folders
(:mod:`sb3_mdgps.run_folder`) included.  The zoo runner (:mod:`sb3_mdgps.zoo`) builds on both.
"""

from sb3_mdgps.evaluation.agents import AgentSpec, builtin_specs, discover_specs
from sb3_mdgps.evaluation.harness import (
    EvalScenario,
    evaluate,
    record_mean_actions,
    run_trial,
    trial_seed,
)
from sb3_mdgps.evaluation.results import EvalResult, TrialResult
from sb3_mdgps.evaluation.table import Table, run_table

__all__ = [
    "AgentSpec",
    "builtin_specs",
    "discover_specs",
    "EvalScenario",
    "evaluate",
    "record_mean_actions",
    "run_trial",
    "trial_seed",
    "EvalResult",
    "TrialResult",
    "Table",
    "run_table",
]
