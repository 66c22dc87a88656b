"""Trajectory-centric RL core of MDGPS (paper, Section III.B): linear-Gaussian local policies,
time-varying linear-Gaussian dynamics fitted to samples, quadratic cost models, LQR and the
KL-constrained LQR update."""

from sb3_mdgps.local.cost import CostDerivatives, QuadraticCost
from sb3_mdgps.local.dynamics import LinearDynamics
from sb3_mdgps.local.fit import DynamicsPrior, NIWPrior, fit_dynamics, transition_tuples
from sb3_mdgps.local.kl import (
    KLConstrainedSolution,
    kl_constrained_lqr,
    kl_penalty,
    policy_kl,
    solve_kl_constrained,
    solve_kl_constrained_per_step,
)
from sb3_mdgps.local.lqr import (
    KLTerm,
    NotPositiveDefiniteError,
    backward_pass,
    forward_pass,
    lqr,
)
from sb3_mdgps.local.policy import LinearGaussianPolicy, geometric_mean
from sb3_mdgps.local.prior import GMMPrior

__all__ = [
    "CostDerivatives",
    "DynamicsPrior",
    "GMMPrior",
    "KLConstrainedSolution",
    "KLTerm",
    "LinearDynamics",
    "LinearGaussianPolicy",
    "NIWPrior",
    "NotPositiveDefiniteError",
    "QuadraticCost",
    "backward_pass",
    "fit_dynamics",
    "forward_pass",
    "geometric_mean",
    "kl_constrained_lqr",
    "kl_penalty",
    "lqr",
    "policy_kl",
    "solve_kl_constrained",
    "solve_kl_constrained_per_step",
    "transition_tuples",
]
