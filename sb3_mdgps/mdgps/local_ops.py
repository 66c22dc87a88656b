"""The calls MDGPS makes into :mod:`sb3_mdgps.local` (dynamics fitting, C-step, Laplace cost
estimates), gathered in one place so the algorithm reads as the paper's Algorithm 2."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    QuadraticCost,
    forward_pass,
    kl_constrained_lqr,
)


def expected_cost(
    policy: LinearGaussianPolicy, dynamics: LinearDynamics, cost: QuadraticCost
) -> float:
    """Laplace estimate of the expected total cost of ``policy`` under ``dynamics``: the
    quadratic cost model's expectation under the forward pass' Gaussian marginals."""
    mu, sigma = forward_pass(dynamics, policy)
    return float(cost.expected(mu, sigma).sum())


def c_step(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    global_lin: LinearGaussianPolicy,
    kl_bound: float,
    eta0: float,
    discount: float = 1.0,
) -> tuple[LinearGaussianPolicy, float, float]:
    """KL-constrained LQR update of one local controller against the linearised global
    policy (Algorithm 2, line 13): returns (controller, eta, total KL)."""
    return kl_constrained_lqr(
        dynamics, cost, global_lin, kl_bound, eta0=float(eta0), discount=discount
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
