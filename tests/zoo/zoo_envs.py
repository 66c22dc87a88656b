"""The point mass with a centre of mass in its info, so the harness can evaluate it in
milliseconds (hyperparameter-search tests).

``info["com"]`` is the mass's position at height 0, so a trial's distance is how far it moved
along +x.  With ``fail_at_step = k`` the k-th step of every episode raises (a training that
crashes).  Importing this module registers it as ``ComPointMass-v0`` (make it as
``"zoo_envs:ComPointMass-v0"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.registration import register, registry

from envs.point_mass import PointMassEnv


class ComPointMassEnv(PointMassEnv):
    def __init__(self, fail_at_step: int | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.fail_at_step = fail_at_step

    def _info(self) -> dict[str, Any]:
        return {**super()._info(), "com": np.array([self._x[0], self._x[1], 0.0])}

    def step(self, action: np.ndarray):
        if self.fail_at_step is not None and self._t + 1 >= self.fail_at_step:
            raise RuntimeError(f"simulated crash at step {self._t + 1}")
        return super().step(action)


if "ComPointMass-v0" not in registry:
    register(id="ComPointMass-v0", entry_point=ComPointMassEnv)

COM_POINT_MASS = "zoo_envs:ComPointMass-v0"
