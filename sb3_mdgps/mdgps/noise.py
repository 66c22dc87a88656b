"""Time-smoothed exploration noise (paper's code: Gaussian filter over time, unit variance)."""

from __future__ import annotations

import numpy as np


def gaussian_kernel(sigma: float) -> np.ndarray:
    """Normalised Gaussian filter weights truncated at 4 sigma (sigma in time steps)."""
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    radius = max(1, int(np.ceil(4.0 * sigma)))
    t = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 * (t / sigma) ** 2)
    return w / w.sum()


def smoothed_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma: float) -> np.ndarray:
    """Standard-normal noise of ``shape`` (..., T, dU) filtered along the time axis (-2).

    White noise filtered by weights w has variance sum(w^2) and lag-k correlation
    exp(-k^2 / (4 sigma^2)); dividing by sqrt(sum(w^2)) restores unit variance per step, so the
    controller's covariance still sets the marginal spread.  ``sigma == 0`` returns white noise.
    """
    if len(shape) < 2:
        raise ValueError(f"shape must be (..., T, dU), got {shape}")
    if sigma == 0:
        return rng.standard_normal(shape)
    w = gaussian_kernel(sigma)
    r = len(w) // 2
    T = shape[-2]
    # Draw the filter's support beyond both ends so every step sees the same statistics.
    white = rng.standard_normal((*shape[:-2], T + 2 * r, shape[-1]))
    idx = np.arange(T)[:, None] + np.arange(len(w))[None, :]  # (T, len(w)) window indices
    out = np.einsum("...tkd,k->...td", white[..., idx, :], w)
    return out / np.sqrt(np.sum(w**2))
