"""Random linear systems and costs shared by the tests of sb3_mdgps.local."""

from __future__ import annotations

import numpy as np

from sb3_mdgps.local import LinearDynamics, LinearGaussianPolicy, QuadraticCost


def random_matrix_with_radius(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """Random n x n matrix rescaled to spectral radius ``radius``."""
    a = rng.standard_normal((n, n))
    return a * (radius / np.max(np.abs(np.linalg.eigvals(a))))


def random_spd(rng: np.random.Generator, n: int, floor: float = 0.1) -> np.ndarray:
    """Random symmetric positive-definite n x n matrix with eigenvalues >= ``floor``."""
    a = rng.standard_normal((n, n))
    return a @ a.T / n + floor * np.eye(n)


def random_dynamics(
    rng: np.random.Generator, T: int, dX: int, dU: int, radius: float, noise: float = 0.01
) -> LinearDynamics:
    """Time-varying dynamics whose state matrices have spectral radius ``radius``."""
    Fx = np.stack([random_matrix_with_radius(rng, dX, radius) for _ in range(T)])
    Fu = rng.standard_normal((T, dX, dU))
    fv = 0.1 * rng.standard_normal((T, dX))
    cov = np.stack([noise * random_spd(rng, dX) for _ in range(T)])
    x0 = rng.standard_normal(dX)
    return LinearDynamics(np.concatenate([Fx, Fu], axis=2), fv, cov, x0, 0.1 * random_spd(rng, dX))


def random_cost(rng: np.random.Generator, T: int, dX: int, dU: int) -> QuadraticCost:
    """Convex quadratic cost with cross terms and linear terms."""
    Cm = np.stack([random_spd(rng, dX + dU) for _ in range(T)])
    return QuadraticCost(Cm, rng.standard_normal((T, dX + dU)), rng.standard_normal(T))


def unstable_loop_linear_cost(
    rng: np.random.Generator, T: int, dX: int, dU: int, radius: float
) -> tuple[LinearDynamics, QuadraticCost, LinearGaussianPolicy]:
    """SUPERball's C-step in miniature: a cost linear in the state (no action cost) and a
    reference policy whose closed loop Fx + Fu K has spectral radius ``radius``, so the
    cost-to-go gradient grows backwards through it."""
    Fu = rng.standard_normal((dX, dU))
    Kr = 0.3 * rng.standard_normal((dU, dX))
    Fx = random_matrix_with_radius(rng, dX, radius) - Fu @ Kr
    dyn = LinearDynamics(
        np.broadcast_to(np.hstack([Fx, Fu]), (T, dX, dX + dU)),
        np.zeros((T, dX)),
        np.broadcast_to(1e-3 * np.eye(dX), (T, dX, dX)),
        np.zeros(dX),
        1e-2 * np.eye(dX),
    )
    cost = QuadraticCost(
        np.zeros((T, dX + dU, dX + dU)),
        np.broadcast_to(np.r_[rng.standard_normal(dX), np.zeros(dU)], (T, dX + dU)),
        np.zeros(T),
    )
    reference = LinearGaussianPolicy(
        np.broadcast_to(Kr, (T, dU, dX)),
        np.zeros((T, dU)),
        np.broadcast_to(0.5 * np.eye(dU), (T, dU, dU)),
    )
    return dyn, cost, reference
