"""A planar point mass with viscous drag: the toy environment of the MDGPS protocol.

The full state is x = [px, py, vx, vy] (m, m/s) and the action a 2-D force (N).  Semi-implicit
Euler with step dt gives exactly linear dynamics x' = A x + B u (see :meth:`linear_model`), and
the cost is quadratic, l(x, u) = 1/2 x^T Q x + 1/2 u^T R u, driving the mass to the origin, so
the optimal controller from every start is known in closed form (LQR).  The observation is the
state plus Gaussian sensor noise, so a policy acting on observations differs from one acting on
the state.  Conditions are a few fixed start positions at rest.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: Start positions (m) of the conditions, at rest.
DEFAULT_STARTS: tuple[tuple[float, float], ...] = (
    (1.0, 0.0),
    (-0.6, 0.8),
    (-0.6, -0.8),
    (0.0, 1.5),
)


class PointMassEnv(gym.Env):
    """Point mass with drag implementing the MDGPS protocol (:mod:`sb3_mdgps.mdgps.protocol`).

    :param starts: start positions (m), one condition each.
    :param dt: control step (s).
    :param mass: mass (kg).
    :param drag: viscous drag coefficient (N s/m).
    :param pos_weight: weight of the squared position error in the cost (1/m^2).
    :param vel_weight: weight of the squared velocity (s^2/m^2).
    :param action_weight: weight of the squared force (1/N^2).
    :param obs_noise: standard deviation of the observation noise (m and m/s).
    :param max_action: bound of the action box (N); the dynamics themselves are linear in any
        force, the box only states the range a controller is expected to use.
    :param max_episode_steps: episode length (steps) after which ``truncated`` is set.
    :param render_mode: None or ``"rgb_array"`` (a top view of the square [-2, 2]^2 m).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        starts: tuple[tuple[float, float], ...] | np.ndarray = DEFAULT_STARTS,
        dt: float = 0.1,
        mass: float = 1.0,
        drag: float = 0.5,
        pos_weight: float = 1.0,
        vel_weight: float = 0.1,
        action_weight: float = 0.1,
        obs_noise: float = 0.01,
        max_action: float = 10.0,
        max_episode_steps: int = 100,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        starts = np.asarray(starts, dtype=np.float64)
        if starts.ndim != 2 or starts.shape[1] != 2 or len(starts) == 0:
            raise ValueError(f"starts must have shape (C, 2) with C >= 1, got {starts.shape}")
        for name, value in (("dt", dt), ("mass", mass), ("max_action", max_action)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        for name, value in (
            ("drag", drag),
            ("pos_weight", pos_weight),
            ("vel_weight", vel_weight),
            ("obs_noise", obs_noise),
        ):
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        if not action_weight > 0:
            raise ValueError(f"action_weight must be > 0 (cost convex in u), got {action_weight}")
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.starts = starts
        self.dt, self.mass, self.drag = float(dt), float(mass), float(drag)
        self.obs_noise = float(obs_noise)
        self.max_episode_steps = int(max_episode_steps)
        self.Q = np.diag([pos_weight, pos_weight, vel_weight, vel_weight])
        self.R = action_weight * np.eye(2)
        self.A, self.B = self.linear_model()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self.action_space = gym.spaces.Box(-max_action, max_action, (2,), np.float32)
        self._x = np.zeros(4)
        self._t = 0

    @property
    def n_conditions(self) -> int:
        """Number of initial conditions (start positions)."""
        return len(self.starts)

    def linear_model(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact dynamics x' = A x + B u: v' = v + dt (u - drag v) / m, p' = p + dt v'."""
        dt, m = self.dt, self.mass
        a = 1.0 - dt * self.drag / m  # velocity decay per step
        eye = np.eye(2)
        A = np.block([[eye, dt * a * eye], [np.zeros((2, 2)), a * eye]])
        B = np.vstack([dt * dt / m * eye, dt / m * eye])
        return A, B

    def _obs(self) -> np.ndarray:
        noise = self.obs_noise * self.np_random.standard_normal(4) if self.obs_noise else 0.0
        return (self._x + noise).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {"state": self._x.copy(), "distance": float(np.linalg.norm(self._x[:2]))}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset to ``options["condition"]``, to ``options["snapshot"]``, or (no option) to a
        random condition."""
        super().reset(seed=seed)
        options = options or {}
        if "snapshot" in options:
            snap = options["snapshot"]
            if not (isinstance(snap, np.ndarray) and snap.shape == (4,)):
                raise ValueError(f"snapshot must come from PointMassEnv.snapshot(), got {snap!r}")
            self._x = snap.copy()
        else:
            if "condition" in options:
                c = options["condition"]
                if not (isinstance(c, (int, np.integer)) and 0 <= c < self.n_conditions):
                    raise ValueError(f"condition must be in [0, {self.n_conditions}), got {c!r}")
            else:
                c = int(self.np_random.integers(self.n_conditions))
            self._x = np.concatenate([self.starts[c], np.zeros(2)])
        self._t = 0
        return self._obs(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = np.asarray(action, dtype=np.float64).reshape(2)
        cost = 0.5 * (self._x @ self.Q @ self._x + u @ self.R @ u)
        self._x = self.A @ self._x + self.B @ u
        self._t += 1
        truncated = self._t >= self.max_episode_steps
        return self._obs(), -float(cost), False, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """A 64 x 64 top view: the mass as a white square, the target (origin) in red."""
        if self.render_mode != "rgb_array":
            return None
        img = np.zeros((64, 64, 3), dtype=np.uint8)

        def pixel(p: np.ndarray) -> tuple[int, int]:
            col, row = np.clip(((p * [1.0, -1.0]) + 2.0) / 4.0 * 63, 0, 63).astype(int)
            return row, col

        r, c = pixel(np.zeros(2))
        img[r, c] = (255, 0, 0)
        r, c = pixel(self._x[:2])
        img[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = 255
        return img

    def snapshot(self) -> np.ndarray:
        """The simulator state (here just x: the dynamics are deterministic)."""
        return self._x.copy()

    def cost(
        self, X: np.ndarray, U: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-step cost 1/2 x^T Q x + 1/2 u^T R u (the negative reward) and its derivatives."""
        X, U = np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64)
        if X.ndim != 2 or U.ndim != 2 or X.shape[1] != 4 or U.shape[1] != 2 or len(X) != len(U):
            raise ValueError(f"cost needs X (T, 4) and U (T, 2), got {X.shape} and {U.shape}")
        T = len(X)
        lx, lu = X @ self.Q, U @ self.R
        l = 0.5 * (np.sum(lx * X, axis=1) + np.sum(lu * U, axis=1))
        lxx = np.broadcast_to(self.Q, (T, 4, 4)).copy()
        luu = np.broadcast_to(self.R, (T, 2, 2)).copy()
        return l, lx, lu, lxx, luu, np.zeros((T, 2, 4))
