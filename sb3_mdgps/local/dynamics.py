"""Time-varying linear-Gaussian dynamics, the model fitted to samples in MDGPS
(paper, Section IV: p(x_{t+1} | x_t, u_t) = N(f_xt x_t + f_ut u_t, F_t))."""

from __future__ import annotations

import numpy as np

from sb3_mdgps.local._linalg import as_float_array, check_psd, check_shape, symmetrize


class LinearDynamics:
    """x_{t+1} ~ N(Fm_t [x_t; u_t] + fv_t, cov_t) for t = 0 .. T-1, x_0 ~ N(x0_mean, x0_cov).

    Args:
        Fm: (T, dX, dX+dU) transition matrices, [f_xt, f_ut] side by side.
        fv: (T, dX) offsets.
        cov: (T, dX, dX) transition noise covariances (positive semi-definite).
        x0_mean: (dX,) initial-state mean.
        x0_cov: (dX, dX) initial-state covariance (positive semi-definite).

    Step T-1 predicts x_T, which carries no cost: it only matters for sampling and fitting.
    Arrays are copied and made read-only.
    """

    def __init__(
        self,
        Fm: np.ndarray,
        fv: np.ndarray,
        cov: np.ndarray,
        x0_mean: np.ndarray,
        x0_cov: np.ndarray,
    ) -> None:
        Fm = as_float_array("Fm", Fm, 3)
        T, dX, dXU = Fm.shape
        if dXU <= dX:
            raise ValueError(f"Fm must have shape (T, dX, dX+dU) with dU >= 1, got {Fm.shape}")
        fv = as_float_array("fv", fv, 2)
        check_shape("fv", fv, (T, dX))
        cov = symmetrize(as_float_array("cov", cov, 3))
        check_shape("cov", cov, (T, dX, dX))
        check_psd("cov", cov)
        x0_mean = as_float_array("x0_mean", x0_mean, 1)
        check_shape("x0_mean", x0_mean, (dX,))
        x0_cov = symmetrize(as_float_array("x0_cov", x0_cov, 2))
        check_shape("x0_cov", x0_cov, (dX, dX))
        check_psd("x0_cov", x0_cov)
        for arr in (Fm, fv, cov, x0_mean, x0_cov):
            arr.setflags(write=False)
        self._Fm, self._fv, self._cov = Fm, fv, cov
        self._x0_mean, self._x0_cov = x0_mean, x0_cov

    @property
    def T(self) -> int:
        """Number of transitions (= number of actions)."""
        return self._Fm.shape[0]

    @property
    def dX(self) -> int:
        """State dimension."""
        return self._Fm.shape[1]

    @property
    def dU(self) -> int:
        """Action dimension."""
        return self._Fm.shape[2] - self._Fm.shape[1]

    @property
    def Fm(self) -> np.ndarray:
        """(T, dX, dX+dU) transition matrices."""
        return self._Fm

    @property
    def Fx(self) -> np.ndarray:
        """(T, dX, dX) state part of Fm."""
        return self._Fm[:, :, : self.dX]

    @property
    def Fu(self) -> np.ndarray:
        """(T, dX, dU) action part of Fm."""
        return self._Fm[:, :, self.dX :]

    @property
    def fv(self) -> np.ndarray:
        """(T, dX) offsets."""
        return self._fv

    @property
    def cov(self) -> np.ndarray:
        """(T, dX, dX) transition noise covariances."""
        return self._cov

    @property
    def x0_mean(self) -> np.ndarray:
        """(dX,) initial-state mean."""
        return self._x0_mean

    @property
    def x0_cov(self) -> np.ndarray:
        """(dX, dX) initial-state covariance."""
        return self._x0_cov

    def predict(self, t: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Mean next state Fm_t [x; u] + fv_t for x (..., dX), u (..., dU)."""
        if not 0 <= t < self.T:
            raise IndexError(f"time step t={t} outside [0, {self.T})")
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        if x.shape[-1:] != (self.dX,) or u.shape[-1:] != (self.dU,):
            raise ValueError(
                f"x and u must end in dX={self.dX} and dU={self.dU}, got {x.shape}, {u.shape}"
            )
        return x @ self.Fx[t].T + u @ self.Fu[t].T + self._fv[t]

    def __repr__(self) -> str:
        return f"LinearDynamics(T={self.T}, dX={self.dX}, dU={self.dU})"
