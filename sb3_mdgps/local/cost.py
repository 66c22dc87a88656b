"""Quadratic cost models c_t(y) = ½ yᵀ Cm_t y + cv_tᵀ y + cc_t over y = [x; u], the local
expansion of the task cost that LQR optimises (paper, Section III.B; the reference expands
the sampled costs to second order and averages the expansions over samples)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sb3_mdgps.local._linalg import as_float_array, check_shape, symmetrize

CostDerivatives = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(l, lx, lu, lxx, luu, lux) of one trajectory: (T,), (T, dX), (T, dU), (T, dX, dX),
(T, dU, dU), (T, dU, dX) (the MDGPS environment protocol's ``env.cost(X, U)``)."""


class QuadraticCost:
    """Per-step cost ½ yᵀ Cm_t y + cv_tᵀ y + cc_t with y = [x_t; u_t], t = 0 .. T-1.

    Args:
        Cm: (T, dX+dU, dX+dU) Hessians (symmetrised; need not be positive definite).
        cv: (T, dX+dU) linear terms.
        cc: (T,) constants.
    """

    def __init__(self, Cm: np.ndarray, cv: np.ndarray, cc: np.ndarray) -> None:
        Cm = symmetrize(as_float_array("Cm", Cm, 3))
        T, dXU, dXU2 = Cm.shape
        if dXU != dXU2:
            raise ValueError(f"Cm must be square in its last two axes, got shape {Cm.shape}")
        cv = as_float_array("cv", cv, 2)
        check_shape("cv", cv, (T, dXU))
        cc = as_float_array("cc", cc, 1)
        check_shape("cc", cc, (T,))
        for arr in (Cm, cv, cc):
            arr.setflags(write=False)
        self._Cm, self._cv, self._cc = Cm, cv, cc

    @property
    def T(self) -> int:
        """Horizon."""
        return self._Cm.shape[0]

    @property
    def dim(self) -> int:
        """dX + dU."""
        return self._Cm.shape[1]

    @property
    def Cm(self) -> np.ndarray:
        """(T, dX+dU, dX+dU) Hessians."""
        return self._Cm

    @property
    def cv(self) -> np.ndarray:
        """(T, dX+dU) linear terms."""
        return self._cv

    @property
    def cc(self) -> np.ndarray:
        """(T,) constants."""
        return self._cc

    @classmethod
    def from_derivatives(
        cls,
        X: np.ndarray,
        U: np.ndarray,
        l: np.ndarray,
        lx: np.ndarray,
        lu: np.ndarray,
        lxx: np.ndarray,
        luu: np.ndarray,
        lux: np.ndarray,
    ) -> QuadraticCost:
        """Second-order expansion of sampled costs, in absolute (x, u) coordinates, averaged
        over samples.

        For each sample i and step t, with y₀ = [x; u] the visited point, H the Hessian
        [[lxx, luxᵀ], [lux, luu]] and g = [lx; lu], the expansion
        l + gᵀ(y − y₀) + ½ (y − y₀)ᵀ H (y − y₀) is rewritten as ½ yᵀ H y + (g − H y₀)ᵀ y +
        (l − gᵀ y₀ + ½ y₀ᵀ H y₀) and the three coefficients are averaged over the N samples.

        Args:
            X: states (N, T, dX); (N, T+1, dX) is accepted and its final state ignored; a
                single sample may be given as (T, dX) together with unbatched derivatives.
            U: actions (N, T, dU) (or (T, dU)).
            l, lx, lu, lxx, luu, lux: the cost tuple of :data:`CostDerivatives` evaluated
                along each sample, stacked over samples: (N, T), (N, T, dX), (N, T, dU),
                (N, T, dX, dX), (N, T, dU, dU), (N, T, dU, dX).
        """
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 2
        arrays = [np.asarray(a, dtype=np.float64) for a in (U, l, lx, lu, lxx, luu, lux)]
        if single:
            X = X[None]
            arrays = [a[None] for a in arrays]
        U, l, lx, lu, lxx, luu, lux = (
            as_float_array(name, a, nd)
            for name, a, nd in zip(
                ("U", "l", "lx", "lu", "lxx", "luu", "lux"),
                arrays,
                (3, 2, 3, 3, 4, 4, 4),
                strict=True,
            )
        )
        X = as_float_array("X", X, 3)
        N, T, dU = U.shape
        dX = X.shape[2]
        if X.shape[:2] == (N, T + 1):
            X = X[:, :T]
        check_shape("X", X, (N, T, dX))
        check_shape("l", l, (N, T))
        check_shape("lx", lx, (N, T, dX))
        check_shape("lu", lu, (N, T, dU))
        check_shape("lxx", lxx, (N, T, dX, dX))
        check_shape("luu", luu, (N, T, dU, dU))
        check_shape("lux", lux, (N, T, dU, dX))

        H = np.empty((N, T, dX + dU, dX + dU))
        H[..., :dX, :dX] = lxx
        H[..., :dX, dX:] = np.swapaxes(lux, -1, -2)
        H[..., dX:, :dX] = lux
        H[..., dX:, dX:] = luu
        H = symmetrize(H)
        g = np.concatenate([lx, lu], axis=-1)
        y0 = np.concatenate([X, U], axis=-1)
        Hy0 = np.einsum("ntij,ntj->nti", H, y0)
        Cm = H.mean(axis=0)
        cv = (g - Hy0).mean(axis=0)
        cc = l - np.einsum("nti,nti->nt", g, y0) + 0.5 * np.einsum("nti,nti->nt", y0, Hy0)
        return cls(Cm, cv, cc.mean(axis=0))

    @classmethod
    def from_samples(
        cls,
        X: np.ndarray,
        U: np.ndarray,
        cost_fn: Callable[[np.ndarray, np.ndarray], CostDerivatives],
    ) -> QuadraticCost:
        """:meth:`from_derivatives` with ``cost_fn(X_i, U_i)`` (e.g. the environment's
        ``cost``) called on each sample's first T states X_i (T, dX) and actions U_i (T, dU).

        Args:
            X: states (N, T, dX) or (N, T+1, dX).
            U: actions (N, T, dU).
        """
        X = as_float_array("X", X, 3)
        U = as_float_array("U", U, 3)
        T = U.shape[1]
        derivs = [cost_fn(X[i, :T], U[i]) for i in range(U.shape[0])]
        stacked = [np.stack([d[j] for d in derivs]) for j in range(6)]
        return cls.from_derivatives(X[:, :T], U, *stacked)

    def evaluate(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Per-step cost (..., T) of states X (..., T, dX) and actions U (..., T, dU)."""
        y = np.concatenate([np.asarray(X, float), np.asarray(U, float)], axis=-1)
        if y.shape[-2:] != (self.T, self.dim):
            raise ValueError(
                f"[X, U] must end in shape (T={self.T}, dX+dU={self.dim}), got {y.shape}"
            )
        quad = 0.5 * np.einsum("...ti,tij,...tj->...t", y, self._Cm, y)
        return quad + np.einsum("...ti,ti->...t", y, self._cv) + self._cc

    def expected(self, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Expected per-step cost (T,) under Gaussian marginals y_t ~ N(mu_t, sigma_t):
        ½ tr(Cm Σ) + ½ μᵀ Cm μ + cvᵀ μ + cc (exact for a quadratic cost)."""
        mu = as_float_array("mu", mu, 2)
        check_shape("mu", mu, (self.T, self.dim))
        sigma = as_float_array("sigma", sigma, 3)
        check_shape("sigma", sigma, (self.T, self.dim, self.dim))
        trace = np.einsum("tij,tji->t", self._Cm, sigma)
        quad = np.einsum("ti,tij,tj->t", mu, self._Cm, mu)
        return 0.5 * (trace + quad) + np.einsum("ti,ti->t", mu, self._cv) + self._cc

    def __repr__(self) -> str:
        return f"QuadraticCost(T={self.T}, dim={self.dim})"
