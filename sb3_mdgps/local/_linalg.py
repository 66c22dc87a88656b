"""Small numerical routines shared by the local-policy modules.

Every matrix that should be symmetric is symmetrised explicitly after arithmetic, because
round-off asymmetry is what makes Cholesky factorisations of nearly singular covariances fail
in long backward passes (a known failure of the reference implementation).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import ParamSpec, TypeVar

import numpy as np
from threadpoolctl import ThreadpoolController

_P = ParamSpec("_P")
_R = TypeVar("_R")


@functools.cache
def _blas_controller() -> ThreadpoolController:
    # Scanning the loaded libraries takes milliseconds; limiting through a kept controller
    # takes microseconds.
    return ThreadpoolController()


def single_threaded_blas(func: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run ``func`` with one BLAS thread, restoring the caller's setting afterwards.

    The matrices of this package have tens to a few hundred rows, too small for BLAS threads
    to pay off: on a busy 2-core machine a round of updates at SUPERball sizes ran 17x
    slower with the default thread count (benchmarks/bench_local.py).
    """

    @functools.wraps(func)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with _blas_controller().limit(limits=1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper


def symmetrize(a: np.ndarray) -> np.ndarray:
    """Return ½(A + Aᵀ) over the last two axes."""
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def as_float_array(name: str, value: object, ndim: int) -> np.ndarray:
    """Convert ``value`` to a float64 array of ``ndim`` dimensions with finite entries.

    Raises:
        ValueError: naming ``name`` if the rank is wrong or an entry is NaN/inf.
    """
    arr = np.array(value, dtype=np.float64)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf)")
    return arr


def check_shape(name: str, arr: np.ndarray, shape: Sequence[int]) -> None:
    """Raise a ValueError naming ``name`` unless ``arr.shape == shape``."""
    if arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {arr.shape}")


def batched_cholesky(name: str, a: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a stack (T, d, d) of positive-definite matrices.

    Raises:
        ValueError: naming ``name`` and the first time step whose matrix is not positive
            definite, with its smallest eigenvalue.
    """
    try:
        return np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        for t in range(a.shape[0]):
            eig = np.linalg.eigvalsh(a[t])
            if eig[0] <= 0.0:
                raise ValueError(
                    f"{name}[{t}] is not positive definite (smallest eigenvalue {eig[0]:.3g})"
                ) from None
        raise ValueError(f"{name} is not positive definite") from None


def check_psd(name: str, a: np.ndarray, rtol: float = 1e-9) -> None:
    """Raise a ValueError naming ``name`` if a stack (T, d, d) has a clearly negative
    eigenvalue (below ``-rtol`` times its largest diagonal entry).

    A Cholesky factorisation of A + rtol·max(diag)·I is the cheap test; eigenvalues are only
    computed to report a failure.
    """
    scale = np.abs(np.diagonal(a, axis1=-2, axis2=-1)).max(axis=-1)
    jitter = (rtol * scale + 1e-300)[..., None, None] * np.eye(a.shape[-1])
    try:
        np.linalg.cholesky(a + jitter)
        return
    except np.linalg.LinAlgError:
        pass
    eig = np.linalg.eigvalsh(a)
    bad = eig[..., 0] < -rtol * scale
    if a.ndim == 2:
        raise ValueError(f"{name} is not positive semi-definite (smallest eigenvalue {eig[0]:.3g})")
    t = int(np.argmax(bad)) if np.any(bad) else int(np.argmin(eig[..., 0]))
    raise ValueError(
        f"{name}[{t}] is not positive semi-definite (smallest eigenvalue {eig[t, 0]:.3g})"
    )


def inv_from_cholesky(chol: np.ndarray) -> np.ndarray:
    """Inverses of matrices A = L Lᵀ given a stack of lower factors L (..., d, d)."""
    eye = np.broadcast_to(np.eye(chol.shape[-1]), chol.shape)
    l_inv = np.linalg.solve(chol, eye)  # triangular, but batched solve is fast enough here
    return symmetrize(np.swapaxes(l_inv, -1, -2) @ l_inv)


def logdet_from_cholesky(chol: np.ndarray) -> np.ndarray:
    """log det A for A = L Lᵀ, from a stack of lower factors L (..., d, d)."""
    return 2.0 * np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(axis=-1)
