"""Time-varying linear-Gaussian controllers, the local policies p_i(u_t | x_t) of MDGPS
(paper, Section III.B)."""

from __future__ import annotations

import numpy as np

from sb3_mdgps.local._linalg import (
    as_float_array,
    batched_cholesky,
    check_shape,
    inv_from_cholesky,
    logdet_from_cholesky,
    symmetrize,
)


class LinearGaussianPolicy:
    """u_t ~ N(K_t x_t + k_t, cov_t) for t = 0 .. T-1.

    Args:
        K: feedback gains, shape (T, dU, dX).
        k: open-loop terms, shape (T, dU).
        cov: action covariances, shape (T, dU, dU); symmetrised, must be positive definite.

    The arrays are copied and made read-only, so the cached Cholesky factors and precisions
    always belong to the stored covariances.
    """

    def __init__(self, K: np.ndarray, k: np.ndarray, cov: np.ndarray) -> None:
        K = as_float_array("K", K, 3)
        T, dU, dX = K.shape
        k = as_float_array("k", k, 2)
        check_shape("k", k, (T, dU))
        cov = symmetrize(as_float_array("cov", cov, 3))
        check_shape("cov", cov, (T, dU, dU))
        chol = batched_cholesky("cov", cov)
        for arr in (K, k, cov, chol):
            arr.setflags(write=False)
        self._K, self._k, self._cov, self._chol = K, k, cov, chol
        self._precision: np.ndarray | None = None

    @classmethod
    def constant(
        cls, T: int, dX: int, dU: int, variance: float = 1.0, k: np.ndarray | None = None
    ) -> LinearGaussianPolicy:
        """Zero-gain controller u_t ~ N(k, variance·I) (the SUPERball runs' initial
        controllers: K = 0, k = 0, covariance init_var·I)."""
        if variance <= 0:
            raise ValueError(f"variance must be > 0, got {variance}")
        k_arr = np.zeros((T, dU)) if k is None else np.broadcast_to(k, (T, dU))
        cov = np.broadcast_to(variance * np.eye(dU), (T, dU, dU))
        return cls(np.zeros((T, dU, dX)), k_arr, cov)

    @property
    def T(self) -> int:
        """Horizon (number of actions)."""
        return self._K.shape[0]

    @property
    def dX(self) -> int:
        """State dimension."""
        return self._K.shape[2]

    @property
    def dU(self) -> int:
        """Action dimension."""
        return self._K.shape[1]

    @property
    def K(self) -> np.ndarray:
        """Feedback gains (T, dU, dX)."""
        return self._K

    @property
    def k(self) -> np.ndarray:
        """Open-loop terms (T, dU)."""
        return self._k

    @property
    def cov(self) -> np.ndarray:
        """Action covariances (T, dU, dU)."""
        return self._cov

    @property
    def chol(self) -> np.ndarray:
        """Lower Cholesky factors L_t of cov_t = L_t L_tᵀ, (T, dU, dU)."""
        return self._chol

    @property
    def precision(self) -> np.ndarray:
        """Inverse covariances cov_t⁻¹ (T, dU, dU)."""
        if self._precision is None:
            prec = inv_from_cholesky(self._chol)
            prec.setflags(write=False)
            self._precision = prec
        return self._precision

    @property
    def log_det_cov(self) -> np.ndarray:
        """log det cov_t, (T,)."""
        return logdet_from_cholesky(self._chol)

    def mean(self, t: int, x: np.ndarray) -> np.ndarray:
        """Mean action K_t x + k_t for x of shape (dX,) or a batch (..., dX)."""
        self._check_t(t)
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1:] != (self.dX,):
            raise ValueError(f"x must end in dimension dX={self.dX}, got shape {x.shape}")
        return x @ self._K[t].T + self._k[t]

    def mean_actions(self, X: np.ndarray) -> np.ndarray:
        """Mean actions K_t x + k_t at every step of a batch of trajectories X (N, T, dX),
        (N, T, dU)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 3 or X.shape[1:] != (self.T, self.dX):
            raise ValueError(f"X must have shape (N, T={self.T}, dX={self.dX}), got {X.shape}")
        return np.einsum("tux,ntx->ntu", self._K, X) + self._k

    def act(
        self,
        t: int,
        x: np.ndarray,
        noise: np.ndarray | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> np.ndarray:
        """Action u = K_t x + k_t + L_t ε at step ``t``.

        Args:
            t: time step in [0, T).
            x: state (dX,) or batch (..., dX).
            noise: standard-normal ε of shape (dU,) or broadcastable to the batch (..., dU);
                pass zeros for the mean action. Drawn from ``rng`` when None.
            rng: generator or seed used only when ``noise`` is None.
        """
        mu = self.mean(t, x)
        if noise is None:
            noise = np.random.default_rng(rng).standard_normal(mu.shape)
        noise = np.asarray(noise, dtype=np.float64)
        if noise.shape[-1:] != (self.dU,):
            raise ValueError(f"noise must end in dimension dU={self.dU}, got shape {noise.shape}")
        return mu + noise @ self._chol[t].T

    def _check_t(self, t: int) -> None:
        if not 0 <= t < self.T:
            raise IndexError(f"time step t={t} outside [0, {self.T})")

    def __repr__(self) -> str:
        return f"LinearGaussianPolicy(T={self.T}, dX={self.dX}, dU={self.dU})"


def geometric_mean(p: LinearGaussianPolicy, q: LinearGaussianPolicy,
                   weight: float) -> LinearGaussianPolicy:
    """The normalised geometric mean p^w q^(1-w) of two linear-Gaussian policies, step by
    step: precision w P_p + (1-w) P_q, and the mean its precision-weighted blend of the two
    means (gains and open-loop terms alike).  ``weight`` 1 gives ``p``, 0 gives ``q``.

    The anchor of MDGPS's C-step with ``c_step_policy_weight`` below 1: a KL bound to it
    holds the new controller near both the global policy (``p``) and the last controller
    (``q``), as a Gaussian product does."""
    if not 0.0 <= weight <= 1.0:
        raise ValueError(f"weight must be in [0, 1], got {weight!r}")
    if (p.T, p.dU, p.dX) != (q.T, q.dU, q.dX):
        raise ValueError(f"policies differ in shape: (T, dU, dX) {(p.T, p.dU, p.dX)} and "
                         f"{(q.T, q.dU, q.dX)}")
    if weight == 1.0:
        return p
    if weight == 0.0:
        return q
    wp, wq = weight * p.precision, (1.0 - weight) * q.precision
    cov = np.linalg.inv(wp + wq)
    K = cov @ (wp @ p.K + wq @ q.K)
    k = np.einsum("tuv,tv->tu", cov, np.einsum("tuv,tv->tu", wp, p.k)
                  + np.einsum("tuv,tv->tu", wq, q.k))
    return LinearGaussianPolicy(K, k, cov)
