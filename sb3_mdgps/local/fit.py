"""Fitting time-varying linear-Gaussian dynamics to sampled trajectories, optionally under a
normal-inverse-Wishart prior (paper, Section IV; Levine & Abbeel 2014, Section 3.3).

Per time step t the N tuples z = [x_t; u_t; x_{t+1}] are summarised by a joint Gaussian,
which is conditioned on [x_t; u_t] to give Fm_t, fv_t and the noise covariance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sb3_mdgps.local._linalg import as_float_array, check_shape, single_threaded_blas, symmetrize
from sb3_mdgps.local.dynamics import LinearDynamics


@dataclass(frozen=True)
class NIWPrior:
    """Normal-inverse-Wishart prior over z = [x_t; u_t; x_{t+1}] for each time step.

    Attributes:
        mu0: (T, D) prior means.
        Phi: (T, D, D) scale matrices (m times the prior covariance).
        m: (T,) pseudo-count of the mean.
        n0: (T,) pseudo-count of the covariance.
    """

    mu0: np.ndarray
    Phi: np.ndarray
    m: np.ndarray
    n0: np.ndarray


class DynamicsPrior(Protocol):
    """What :func:`fit_dynamics` needs of a prior (e.g. :class:`~sb3_mdgps.local.GMMPrior`)."""

    def eval(self, points: np.ndarray) -> NIWPrior:
        """Prior for each time step from that step's tuples ``points`` (T, N, D)."""
        ...


def transition_tuples(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Stack [x_t; u_t; x_{t+1}] for X (N, T+1, dX), U (N, T, dU) into (N, T, 2 dX + dU)."""
    X = as_float_array("X", X, 3)
    U = as_float_array("U", U, 3)
    N, T, _ = U.shape
    if X.shape[:2] != (N, T + 1):
        raise ValueError(f"X must have shape (N={N}, T+1={T + 1}, dX), got {X.shape}")
    return np.concatenate([X[:, :T], U, X[:, 1:]], axis=-1)


@single_threaded_blas
def fit_dynamics(
    X: np.ndarray,
    U: np.ndarray,
    prior: DynamicsPrior | None = None,
    *,
    regularization: float = 1e-6,
    min_variance: float = 1e-6,
    relative_regularization: float = 0.0,
) -> LinearDynamics:
    """Fit x_{t+1} ~ N(Fm_t [x_t; u_t] + fv_t, cov_t) to N trajectories.

    Without a prior the joint Gaussian of each step is the maximum-likelihood one (needs
    N >= 2; with N < dX + dU + 1 it is rank deficient and only ``regularization`` keeps
    the conditioning defined). With a normal-inverse-Wishart prior (μ₀, Φ, m, n₀) the
    covariance is the posterior estimate

        Σ = (N S + Φ + N m/(N + m) (z̄ − μ₀)(z̄ − μ₀)ᵀ) / (N + n₀),  mean z̄,

    with S the empirical (1/N) covariance; Σ is full rank for any N >= 1 when Φ is.
    Conditioning then gives Fm = Σ_{x',xu} Σ_{xu,xu}⁻¹ and cov = Σ_{x',x'} − Fm Σ_{xu,x'},
    which is positive semi-definite by construction.

    Args:
        X: states (N, T+1, dX), x_0 .. x_T of each trajectory.
        U: actions (N, T, dU).
        prior: optional prior, e.g. a :class:`~sb3_mdgps.local.GMMPrior` already updated
            with these (and recent) samples.
        regularization: added to the diagonal of the [x_t; u_t] block before conditioning
            (the diagonal only; the reference added it to every entry).
        relative_regularization: r >= 0; each variance on the diagonal of the [x_t; u_t]
            block is also multiplied by (1 + r) before conditioning: a ridge in units of
            each dimension's own variance, so it acts alike on positions (m), velocities
            (m/s) and actions, unlike the absolute ``regularization``.
        min_variance: added to the diagonal of the noise and initial-state covariances so
            they stay positive definite when the data determine them exactly.

    Returns:
        LinearDynamics with x0_mean, x0_cov the empirical moments of X[:, 0] (+ floor).
    """
    Z = transition_tuples(X, U)
    N, T, D = Z.shape
    dX = X.shape[2]
    dXU = D - dX
    if prior is None and N < 2:
        raise ValueError(f"fit_dynamics needs N >= 2 samples without a prior, got N={N}")
    if regularization < 0 or min_variance < 0 or relative_regularization < 0:
        raise ValueError(
            f"regularization, min_variance and relative_regularization must be >= 0, got "
            f"{regularization}, {min_variance}, {relative_regularization}"
        )

    Zt = np.ascontiguousarray(np.swapaxes(Z, 0, 1))  # (T, N, D)
    mean = Zt.mean(axis=1)
    dev = Zt - mean[:, None]
    sigma = np.swapaxes(dev, 1, 2) @ dev  # N times the empirical covariance
    if prior is None:
        sigma /= N
    else:
        niw = prior.eval(Zt)
        check_shape("prior mu0", niw.mu0, (T, D))
        check_shape("prior Phi", niw.Phi, (T, D, D))
        m = np.broadcast_to(np.asarray(niw.m, dtype=np.float64), (T,))
        n0 = np.broadcast_to(np.asarray(niw.n0, dtype=np.float64), (T,))
        d = mean - niw.mu0
        sigma += niw.Phi
        sigma += (N * m / (N + m))[:, None, None] * d[:, :, None] * d[:, None, :]
        sigma /= (N + n0)[:, None, None]

    # Only the blocks used below are symmetrised (the full (T, D, D) pass is costly).
    a = symmetrize(sigma[:, :dXU, :dXU]) + regularization * np.eye(dXU)
    if relative_regularization > 0:
        diag = np.einsum("tii->ti", a)  # a writable view of each step's diagonal
        diag *= 1.0 + relative_regularization
    b = sigma[:, :dXU, dXU:]
    Fm = np.swapaxes(np.linalg.solve(a, b), 1, 2)  # (T, dX, dXU)
    fv = mean[:, dXU:] - np.einsum("tij,tj->ti", Fm, mean[:, :dXU])
    cov = symmetrize(sigma[:, dXU:, dXU:] - Fm @ b) + min_variance * np.eye(dX)

    x0 = X[:, 0]
    x0_mean = x0.mean(axis=0)
    x0_dev = x0 - x0_mean
    x0_cov = x0_dev.T @ x0_dev / max(N - 1, 1) + min_variance * np.eye(dX)
    return LinearDynamics(Fm, fv, cov, x0_mean, x0_cov)
