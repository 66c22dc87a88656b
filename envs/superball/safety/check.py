"""Is a commanded action safe?  Its static cable tensions against the limit (Section IV.A).

The paper replaces a commanded motor setting by the nearest one of its safe database.  A
sampled database cannot hold every safe setting, so replacing *every* command would also move
safe ones (the all-relaxed action, for one, to some random member).  :class:`TensionCheck`
lets the projector pass a safe command through untouched: it solves the command's
gravity-free equilibrium with the same model and tolerance the builder screens candidates
with, so a command is safe exactly when the builder would have kept it.

The env checks one command per control step, so a single setting takes a compiled path
(:meth:`~envs.superball.safety.tension_model.TensionModel.equilibrium_one`: the batch's start,
Newton steps and line search, tensions equal to about 1e-10 N).  A verdict it gives within
:data:`DECISIVE_MARGIN` of the limit, or without converging, is taken from the batched solve
the builder uses instead, so no action changes side.  The last few verdicts are kept, since
commands often repeat (a policy holding a setting, the projection of an unsafe command).
"""

from __future__ import annotations

import numpy as np

from envs.superball.actions import action_to_rest_lengths
from envs.superball.geometry import N_ACTUATED
from envs.superball.params import NORMAL, SuperBallParams
from envs.superball.safety.builder import SCREEN_TOL
from envs.superball.safety.tension_model import TensionModel

#: N: a single-setting verdict this close to the limit is confirmed by the batched solve (the
#: two paths agree to about 1e-10 N; this leaves seven orders of magnitude).
DECISIVE_MARGIN = 1e-3
#: Verdicts remembered (per check, keyed by the exact action).
CACHE_SIZE = 64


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
        self._cache: dict[bytes, float] = {}
        #: how many single-setting verdicts were confirmed by the batched solve
        self.confirmations = 0

    def max_tensions(self, actions: np.ndarray) -> np.ndarray:
        """Largest of the 24 tensions (B,) in N of actions (B, 12) in [-1, 1]; ``inf`` where
        no equilibrium was found (such a setting is never called safe)."""
        a = self._validate(actions)
        eq = self.model.equilibrium(action_to_rest_lengths(a, self.params))
        return np.where(eq.converged, eq.tensions.max(axis=1), np.inf)

    def is_safe(self, actions: np.ndarray) -> np.ndarray:
        """(B,) bool: every tension below the limit, as the builder decides membership."""
        a = self._validate(actions)
        if a.shape[0] == 1:
            return np.array([self._max_tension_one(a[0]) < self.tension_limit])
        return self.max_tensions(a) < self.tension_limit

    def max_tension_one(self, action: np.ndarray) -> float:
        """:meth:`max_tensions` of one action (12,), by the single-setting path."""
        return self._max_tension_one(self._validate_one(action))

    def is_safe_one(self, action: np.ndarray) -> bool:
        """:meth:`is_safe` of one action (12,) (what the projector asks every control step)."""
        return self._max_tension_one(self._validate_one(action)) < self.tension_limit

    # --- internals ----------------------------------------------------------------------
    def _validate(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != N_ACTUATED:
            raise ValueError(f"actions must have shape (B, 12), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions contain non-finite values")
        if np.any(np.abs(a) > 1.0):
            raise ValueError(f"actions must lie in [-1, 1], got extremes {a.min():g}, {a.max():g}")
        return a

    def _validate_one(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        # One comparison screens the common case: NaN and inf fail it too.
        if a.shape == (N_ACTUATED,) and np.all(np.abs(a) <= 1.0):
            return a
        if a.shape != (N_ACTUATED,):
            raise ValueError(f"action must have shape (12,), got {a.shape}")
        return self._validate(a[None])[0]  # raises, naming the fault

    def _max_tension_one(self, a: np.ndarray) -> float:
        key = a.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        tension, _, _, converged = self.model.equilibrium_one(
            action_to_rest_lengths(a, self.params))
        t = float(tension.max()) if converged else np.inf
        if not converged or abs(t - self.tension_limit) <= DECISIVE_MARGIN:
            self.confirmations += 1
            t = float(self.max_tensions(a[None])[0])
        if len(self._cache) >= CACHE_SIZE:
            try:  # oldest first; another thread may have removed it already
                del self._cache[next(iter(self._cache))]
            except (KeyError, StopIteration, RuntimeError):
                pass
        self._cache[key] = t
        return t
