"""Linearisation of the global policy around the samples (the pi-bar of the C-step).

The KL-constrained LQR update needs the global policy as a time-varying linear-Gaussian
policy on the *state*, pi_t(u | x) ~ N(K_t x + k_t, S_t), although the network acts on the
observation.  Per time step we fit a joint Gaussian over (x_t, pi(o_t)) from the N samples,
with a normal-inverse-Wishart prior from the pooled (x, pi(o)) pairs of all time steps, and
condition it on x; S_t adds the network's own action variance (Montgomery & Levine 2016,
Section 4; the paper's Algorithm 2, line 13).
"""

from __future__ import annotations

import numpy as np

from sb3_mdgps.local import LinearGaussianPolicy

#: Relative ridge added to the state covariance before conditioning on it.
STATE_COV_RIDGE = 1e-6


def linearize_policy(
    X: np.ndarray,
    U: np.ndarray,
    action_var: np.ndarray,
    prior_strength: float = 1.0,
) -> LinearGaussianPolicy:
    """Fit pi_t(u | x) = N(K_t x + k_t, S_t) to states X (N, T, dX) and the global policy's
    mean actions U (N, T, dU) at those samples.

    The prior's mean and covariance are those of all N*T pairs; its strength (pseudo-counts
    m = n0 = prior_strength * (dX + dU + 2)) keeps the per-step covariance well conditioned
    when N is smaller than dX.  Posterior covariance per step:
    (n0 S0 + N S_t + N m / (N + m) (mean_t - mu0)(mean_t - mu0)^T) / (N + n0).
    """
    X, U = np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64)
    if X.ndim != 3 or U.ndim != 3 or X.shape[:2] != U.shape[:2]:
        raise ValueError(f"X must be (N, T, dX) and U (N, T, dU), got {X.shape} and {U.shape}")
    if not prior_strength > 0:
        raise ValueError(f"prior_strength must be > 0, got {prior_strength}")
    N, T, dX = X.shape
    dU = U.shape[2]
    var = np.broadcast_to(np.asarray(action_var, dtype=np.float64), (dU,))
    Y = np.concatenate([X, U], axis=2)  # (N, T, dX + dU)
    flat = Y.reshape(N * T, -1)
    mu0 = flat.mean(axis=0)
    S0 = np.cov(flat, rowvar=False, bias=True).reshape(dX + dU, dX + dU)
    n0 = m = prior_strength * (dX + dU + 2)

    mean_t = Y.mean(axis=0)  # (T, d)
    diff = Y - mean_t
    S_emp = np.einsum("nti,ntj->tij", diff, diff) / N
    dm = mean_t - mu0
    sigma = (n0 * S0 + N * S_emp + (N * m / (N + m)) * np.einsum("ti,tj->tij", dm, dm)) / (N + n0)
    mu = (N * mean_t + m * mu0) / (N + m)

    Sxx = sigma[:, :dX, :dX]
    ridge = STATE_COV_RIDGE * max(1.0, float(np.mean(np.diagonal(S0)[:dX])))
    Sxx = Sxx + ridge * np.eye(dX)
    Sux = sigma[:, dX:, :dX]
    K = np.linalg.solve(Sxx, np.swapaxes(Sux, 1, 2)).swapaxes(1, 2)  # Sux Sxx^-1
    k = mu[:, dX:] - np.einsum("tux,tx->tu", K, mu[:, :dX])
    S = sigma[:, dX:, dX:] - np.einsum("tux,tvx->tuv", K, Sux) + np.diag(var)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    return LinearGaussianPolicy(K, k, S)
