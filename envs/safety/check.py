"""Is a commanded action safe?  Its static cable tensions against the limit (Section IV.A).

The paper replaces a commanded motor setting by the nearest one of its safe database.  A
sampled database cannot hold every safe setting, so replacing *every* command would also move
safe ones (the all-relaxed action, for one, to some random member).  :class:`TensionCheck`
lets the projector pass a safe command through untouched: it solves the command's
gravity-free equilibrium with the same model and tolerance the builder screens candidates
with, so a command is safe exactly when the builder would have kept it.
"""

from __future__ import annotations

import numpy as np

from envs.safety.builder import SCREEN_TOL
from envs.safety.tension_model import TensionModel
from envs.superball.actions import action_to_rest_lengths
from envs.superball.geometry import N_ACTUATED
from envs.superball.params import NORMAL, SuperBallParams


class TensionCheck:
    """Largest equilibrium tension of actions, and whether it stays below the limit.

    :param params: the robot (the model uses its rod, cable and motor parameters).
    :param tension_limit: N, default ``params.safe_tension_limit``.
    :param model: the tension model; default ``TensionModel(params, tol=SCREEN_TOL)``, the
        builder's screening model.  One setting costs one warm-started solve: the model's
        second-order Taylor start leaves about two Newton steps.
    """

    def __init__(
        self,
        params: SuperBallParams = NORMAL,
        *,
        tension_limit: float | None = None,
        model: TensionModel | None = None,
    ) -> None:
        limit = params.safe_tension_limit if tension_limit is None else float(tension_limit)
        if not (np.isfinite(limit) and limit > 0):
            raise ValueError(f"tension_limit must be a finite value > 0 N, got {limit}")
        self.params = params
        self.tension_limit = limit
        self.model = TensionModel(params, tol=SCREEN_TOL) if model is None else model

    def max_tensions(self, actions: np.ndarray) -> np.ndarray:
        """Largest of the 24 tensions (B,) in N of actions (B, 12) in [-1, 1]; ``inf`` where
        no equilibrium was found (such a setting is never called safe)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != N_ACTUATED:
            raise ValueError(f"actions must have shape (B, 12), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions contain non-finite values")
        if np.any(np.abs(a) > 1.0):
            raise ValueError(f"actions must lie in [-1, 1], got extremes {a.min():g}, {a.max():g}")
        eq = self.model.equilibrium(action_to_rest_lengths(a, self.params))
        return np.where(eq.converged, eq.tensions.max(axis=1), np.inf)

    def is_safe(self, actions: np.ndarray) -> np.ndarray:
        """(B,) bool: every tension below the limit, as the builder decides membership."""
        return self.max_tensions(actions) < self.tension_limit
