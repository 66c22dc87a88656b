"""A planar roller whose distances are known in closed form, for harness tests.

The action (2,) in [-1, 1] is the velocity (m/s) of the centre of mass for one step of ``dt``;
with ``slip > 0`` each step adds seeded Gaussian noise (std ``slip`` m), so results depend on
the seed. With ``blowup_step = k`` the k-th step throws the roller 100 m (a simulation blow-up).
Condition i starts at (i, -i) m. ``info["max_tension"]`` is 100 N per m/s of speed.
Importing this module registers it as ``Roller-v0`` (make it as ``"eval_envs:Roller-v0"``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import register, registry


class RollerEnv(gym.Env):
    def __init__(
        self,
        dt: float = 0.1,
        slip: float = 0.0,
        n_conditions: int = 3,
        blowup_step: int | None = None,
    ) -> None:
        self.dt, self.slip, self.n_conditions = dt, slip, n_conditions
        self.blowup_step = blowup_step
        self._t = 0
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._p = np.zeros(2)
        self.last_condition: int | None = None

    def _info(self, speed: float = 0.0) -> dict[str, Any]:
        return {"com": np.array([*self._p, 0.5]), "max_tension": 100.0 * speed}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        c = int((options or {}).get("condition", 0))
        self.last_condition = c
        self._p = np.array([float(c), -float(c)])
        self._t = 0
        return self._p.astype(np.float32), self._info()

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        self._p = self._p + self.dt * a
        self._t += 1
        if self._t == self.blowup_step:
            self._p = self._p + np.array([-100.0, 0.0])
        if self.slip:
            self._p = self._p + self.slip * self.np_random.standard_normal(2)
        return self._p.astype(np.float32), float(a[0]), False, False, self._info(np.linalg.norm(a))


if "Roller-v0" not in registry:
    register(id="Roller-v0", entry_point=RollerEnv, max_episode_steps=50)

ROLLER = "eval_envs:Roller-v0"
