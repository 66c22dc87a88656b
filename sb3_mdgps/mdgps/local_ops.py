"""The calls MDGPS makes into :mod:`sb3_mdgps.local` (dynamics fitting, C-step, Laplace cost
estimates), gathered in one place so the algorithm reads as the paper's Algorithm 2."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    QuadraticCost,
    forward_pass,
    kl_constrained_lqr,
    solve_kl_constrained_per_step,
)


def expected_cost(
    policy: LinearGaussianPolicy, dynamics: LinearDynamics, cost: QuadraticCost
) -> float:
    """Laplace estimate of the expected total cost of ``policy`` under ``dynamics``: the
    quadratic cost model's expectation under the forward pass' Gaussian marginals; NaN where
    the forward pass overflows (a fitted closed loop that grows over the horizon), which the
    step rule reads as "not measured"."""
    with np.errstate(over="ignore", invalid="ignore"):
        mu, sigma = forward_pass(dynamics, policy)
    if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(sigma))):
        return math.nan
    return float(cost.expected(mu, sigma).sum())


def c_step(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    global_lin: LinearGaussianPolicy,
    step_kl: float,
    eta0: float | np.ndarray,
    discount: float = 1.0,
    per_step: bool = False,
) -> tuple[LinearGaussianPolicy, float | np.ndarray, float]:
    """KL-constrained LQR update of one local controller against the linearised global
    policy (Algorithm 2, line 13) with ``step_kl`` per time step: the bound is step_kl * T
    on the segment's total KL, or step_kl on each step's with ``per_step``.  Returns
    (controller, eta (a (T,) array with ``per_step``), total KL)."""
    if per_step:
        sol = solve_kl_constrained_per_step(
            dynamics, cost, global_lin, step_kl, eta0=eta0, discount=discount
        )
        return sol.policy, sol.eta, sol.kl
    return kl_constrained_lqr(
        dynamics, cost, global_lin, step_kl * dynamics.T, eta0=float(eta0), discount=discount
    )


def make_dynamics_prior(kwargs: dict[str, Any]) -> Any:
    """A fresh GMM prior for one condition-segment's dynamics."""
    from sb3_mdgps.local import GMMPrior

    return GMMPrior(**kwargs)


def fit_dynamics_with_prior(
    X: np.ndarray, U: np.ndarray, prior: Any, relative_regularization: float
) -> LinearDynamics:
    """Update ``prior`` with this iteration's transitions and fit the dynamics to X (N, T+1,
    dX), U (N, T, dU) under it, the [x; u] variances scaled by 1 + relative_regularization."""
    from sb3_mdgps.local import fit_dynamics

    prior.update(X, U)
    return fit_dynamics(X, U, prior=prior, relative_regularization=relative_regularization)
