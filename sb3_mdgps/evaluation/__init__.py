"""The shared evaluation harness and the paper's Table I runner."""

from sb3_mdgps.evaluation.agents import AgentSpec, builtin_specs, discover_specs
from sb3_mdgps.evaluation.harness import EvalScenario, evaluate, run_trial, trial_seed
from sb3_mdgps.evaluation.results import EvalResult, TrialResult
from sb3_mdgps.evaluation.table import Table, run_table

__all__ = [
    "AgentSpec",
    "builtin_specs",
    "discover_specs",
    "EvalScenario",
    "evaluate",
    "run_trial",
    "trial_seed",
    "EvalResult",
    "TrialResult",
    "Table",
    "run_table",
]
