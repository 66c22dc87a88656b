"""Reference answers for the MDGPS tests: the exact LQR optimum of the point-mass env and the
cost of a policy run from each condition (:func:`envs.control_suite.policy_costs`)."""

from __future__ import annotations

import numpy as np

from envs.control_suite import policy_costs
from envs.point_mass import PointMassEnv
from sb3_mdgps.local import LinearDynamics, QuadraticCost, lqr

__all__ = ["optimal_cost", "policy_costs"]


def optimal_cost(env: PointMassEnv, x0: np.ndarray, horizon: int) -> float:
    """Minimum total cost over ``horizon`` steps from x0, by LQR on the exact linear model."""
    A, B = env.linear_model()
    dX, dU = B.shape
    H = horizon
    dyn = LinearDynamics(
        np.broadcast_to(np.hstack([A, B]), (H, dX, dX + dU)),
        np.zeros((H, dX)),
        np.zeros((H, dX, dX)),
        x0,
        np.zeros((dX, dX)),
    )
    Cm = np.zeros((H, dX + dU, dX + dU))
    Cm[:, :dX, :dX], Cm[:, dX:, dX:] = env.Q, env.R
    ctrl = lqr(dyn, QuadraticCost(Cm, np.zeros((H, dX + dU)), np.zeros(H)))
    x, total = np.array(x0, dtype=float), 0.0
    for t in range(H):
        u = ctrl.K[t] @ x + ctrl.k[t]
        total += float(env.cost(x[None], u[None])[0][0])
        x = A @ x + B @ u
    return total
