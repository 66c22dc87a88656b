"""The per-step cost of SUPERball for model-based methods (paper, Sec. V.A).

``l(x, u) = -w_v * v_com(x) . h + (w_u / 2) * |u|^2``

with ``v_com`` the centre-of-mass velocity (the mean of the 12 rod-end velocities, linear in
the 96-D state), ``h`` the unit heading (+x of the world) and ``u`` the normalised action in
[-1, 1]^12.  The paper rolls "as quickly as possible" with the cost being the negative mean
rod-end velocity; its code weighted it ``w_v = 25`` and used no action cost (``w_u = 0``).
The cost is linear in ``x`` and quadratic in ``u``, so its derivatives are exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from envs.superball.geometry import N_ACTUATED, N_NODES
from envs.superball.state import NODE_VEL, STATE_DIM, com_velocity

#: Weight of the centre-of-mass velocity term (1/(m/s)), as the paper's code.
DEFAULT_VELOCITY_WEIGHT = 25.0
#: Weight of the action penalty; the paper used none.
DEFAULT_ACTION_WEIGHT = 0.0

CostExpansion = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class VelocityCost:
    """Negative heading velocity of the centre of mass plus an optional action penalty."""

    velocity_weight: float = DEFAULT_VELOCITY_WEIGHT
    action_weight: float = DEFAULT_ACTION_WEIGHT
    heading: tuple[float, float, float] = (1.0, 0.0, 0.0)
    _grad_x: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("velocity_weight", "action_weight"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.action_weight < 0.0:
            raise ValueError(f"action_weight must be >= 0, got {self.action_weight!r}")
        h = np.asarray(self.heading, dtype=np.float64)
        if h.shape != (3,) or not np.isclose(np.linalg.norm(h), 1.0):
            raise ValueError(f"heading must be a unit 3-vector, got {self.heading!r}")
        # d v_com.h / dx: h / 12 on each node's velocity entries, zero elsewhere.
        grad = np.zeros(STATE_DIM)
        grad[NODE_VEL] = np.tile(h / N_NODES, N_NODES)
        object.__setattr__(self, "_grad_x", -self.velocity_weight * grad)

    def __call__(self, X: np.ndarray, U: np.ndarray) -> CostExpansion:
        """Cost and derivatives for states ``X`` (T, 96) and actions ``U`` (T, 12).

        Returns ``(l, lx, lu, lxx, luu, lux)`` with shapes (T,), (T, 96), (T, 12),
        (T, 96, 96), (T, 12, 12), (T, 12, 96).
        """
        X = np.asarray(X, dtype=np.float64)
        U = np.asarray(U, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != STATE_DIM:
            raise ValueError(f"X must have shape (T, {STATE_DIM}), got {X.shape}")
        if U.ndim != 2 or U.shape[1] != N_ACTUATED:
            raise ValueError(f"U must have shape (T, {N_ACTUATED}), got {U.shape}")
        if X.shape[0] != U.shape[0]:
            raise ValueError(f"X and U need the same length T, got {X.shape[0]} and {U.shape[0]}")
        T = X.shape[0]
        h = np.asarray(self.heading)
        w_u = self.action_weight
        l = -self.velocity_weight * (com_velocity(X) @ h) + 0.5 * w_u * np.sum(U**2, axis=1)
        lx = np.broadcast_to(self._grad_x, (T, STATE_DIM)).copy()
        lu = w_u * U
        lxx = np.zeros((T, STATE_DIM, STATE_DIM))
        luu = np.broadcast_to(w_u * np.eye(N_ACTUATED), (T, N_ACTUATED, N_ACTUATED)).copy()
        lux = np.zeros((T, N_ACTUATED, STATE_DIM))
        return l, lx, lu, lxx, luu, lux
