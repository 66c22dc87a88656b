"""Trajectory-centric RL of one local controller (Levine & Abbeel 2014, the method the paper's
appendix uses for Table II): sample, fit time-varying linear-Gaussian dynamics under a GMM
prior, and take a KL-constrained LQR step away from the controller that was sampled, with the
classic step-size adjustment (reference/mdgps.md, steps 2, 3, 6, 7; the "reference" policy
of the KL bound is the previous controller, not a global policy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sb3_mdgps.local import (
    CostDerivatives,
    GMMPrior,
    LinearDynamics,
    LinearGaussianPolicy,
    QuadraticCost,
    fit_dynamics,
    forward_pass,
    solve_kl_constrained,
)

#: Clip range of one iteration's step-multiplier change (reference's [0.1, 5]).
NEW_MULT_BOUNDS = (0.1, 5.0)
#: Floor of the gap between predicted and actual improvement in the step rule.
MIN_IMPROVEMENT_GAP = 1e-4

CostFn = Callable[[np.ndarray, np.ndarray], CostDerivatives]


@dataclass(frozen=True)
class TrajOptConfig:
    """Hyper-parameters of the local controllers' updates.

    Attributes:
        init_var: variance of the initial zero-mean controller N(0, init_var·I), in the
            normalised action units [-1, 1] (the paper's SUPERball runs: K = 0, k = 0); 1
            explores the whole range, which the slow motors (0.2 m/s) low-pass anyway.
        base_kl_step: KL bound per time step; ε = base_kl_step · step_mult · T (the paper's
            SUPERball runs: 1.0; 0.2 learned markedly slower here in a 10-iteration probe).
        min_step_mult, max_step_mult: bounds of the step multiplier (reference: 0.1, 10).
        prior: keyword arguments of :class:`~sb3_mdgps.local.GMMPrior` (the reference's
            SUPERball settings, clustered in a 16-D principal subspace for speed).
    """

    init_var: float = 1.0
    base_kl_step: float = 1.0
    min_step_mult: float = 0.1
    max_step_mult: float = 10.0
    prior: dict[str, Any] = field(
        default_factory=lambda: {
            "max_clusters": 40,
            "min_samples_per_cluster": 40,
            "max_samples": 20,
            "projection_dim": 16,
        }
    )

    def __post_init__(self) -> None:
        for name in ("init_var", "base_kl_step", "min_step_mult"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not self.max_step_mult >= self.min_step_mult:
            raise ValueError(
                f"max_step_mult must be >= min_step_mult={self.min_step_mult}, "
                f"got {self.max_step_mult!r}"
            )


def laplace_cost(
    policy: LinearGaussianPolicy, dynamics: LinearDynamics, cost: QuadraticCost
) -> float:
    """Expected total cost of ``policy`` under ``dynamics`` and the quadratic cost model
    (exact for the Gaussian forward-pass marginals): the reference's Laplace estimate."""
    mu, sigma = forward_pass(dynamics, policy)
    return float(cost.expected(mu, sigma).sum())


def adjusted_step_mult(
    step_mult: float, predicted: float, actual: float, low: float, high: float
) -> float:
    """Classic step rule: scale by predicted / (2 (predicted − actual)), clipped to
    :data:`NEW_MULT_BOUNDS`, then bound the multiplier to [low, high].

    An actual improvement close to the predicted one grows the step (up to 5×); one much
    smaller, or a deterioration, shrinks it (down to 0.1×).
    """
    new_mult = predicted / (2.0 * max(MIN_IMPROVEMENT_GAP, predicted - actual))
    new_mult = float(np.clip(new_mult, *NEW_MULT_BOUNDS))
    return float(np.clip(step_mult * new_mult, low, high))


@dataclass(frozen=True)
class UpdateStats:
    """What one update did: KL bound and achieved KL (total over the horizon), the η
    found, the search's status, the step multiplier used, and the sampled controller's
    Laplace cost under the new fit."""

    kl_bound: float
    kl: float
    eta: float
    status: str
    step_mult: float
    laplace_cost: float


@dataclass
class _Fit:
    dynamics: LinearDynamics
    cost: QuadraticCost
    sampled: LinearGaussianPolicy
    new: LinearGaussianPolicy


class SegmentLearner:
    """One local controller p(u_t | x_t), t < T, trained by KL-constrained LQR on samples.

    Args:
        T: horizon (steps); dX, dU: state and action dimensions.
        config: hyper-parameters.
        seed: seed of the GMM prior's initialisation.
    """

    def __init__(self, T: int, dX: int, dU: int, config: TrajOptConfig, seed: int = 0) -> None:
        for name, value in (("T", T), ("dX", dX), ("dU", dU)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        self.config = config
        self.controller = LinearGaussianPolicy.constant(T, dX, dU, variance=config.init_var)
        self.prior = GMMPrior(**config.prior, random_state=seed)
        self.step_mult = 1.0
        self.eta = 1.0
        self.n_updates = 0
        self._last: _Fit | None = None

    @property
    def T(self) -> int:
        """Horizon of the controller."""
        return self.controller.T

    def update(self, X: np.ndarray, U: np.ndarray, cost_fn: CostFn) -> UpdateStats:
        """One iteration from this controller's samples X (N, T+1, dX), U (N, T, dU).

        The cost is expanded with ``cost_fn(X_i, U_i)`` (the env's ``cost``), the dynamics
        fitted under the GMM prior refreshed with these samples, the step multiplier adjusted
        from the last update's predicted against actual improvement, and the controller
        replaced by the KL-constrained LQR solution with bound base_kl_step · step_mult · T.
        """
        if U.shape[1] != self.T:
            raise ValueError(f"U has horizon {U.shape[1]}, the controller has T={self.T}")
        cfg = self.config
        cost = QuadraticCost.from_samples(X, U, cost_fn)
        self.prior.update(X, U)
        dynamics = fit_dynamics(X, U, prior=self.prior)
        sampled = self.controller
        current = laplace_cost(sampled, dynamics, cost)
        last = self._last
        if last is not None and last.new is sampled:
            prev = laplace_cost(last.sampled, last.dynamics, last.cost)
            predicted = prev - laplace_cost(last.new, last.dynamics, last.cost)
            actual = prev - current
            self.step_mult = adjusted_step_mult(
                self.step_mult, predicted, actual, cfg.min_step_mult, cfg.max_step_mult
            )
        kl_bound = cfg.base_kl_step * self.step_mult * self.T
        sol = solve_kl_constrained(dynamics, cost, sampled, kl_bound, eta0=self.eta)
        self.eta = sol.eta
        self.controller = sol.policy
        self._last = _Fit(dynamics, cost, sampled, sol.policy)
        self.n_updates += 1
        return UpdateStats(kl_bound, sol.kl, sol.eta, sol.status, self.step_mult, current)
