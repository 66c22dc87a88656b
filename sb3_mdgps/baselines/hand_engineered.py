"""The hand-engineered punctuated rolling gait (paper, Sec. III.A and Table I, last column).

SUPERball's basic locomotion strategy: contract the actuated cable of the current ground face,
which shrinks the base triangle until the robot tips onto the next face, hold, relax, and
repeat on the next face. The six ring faces of :data:`geometry.RING_FACES` each have exactly
one actuated edge and are listed in the order the robot rolls through them, so the gait is a
fixed timetable over that ring, entered at the face the episode starts on.

The controller is open loop except for one look at the 96-D state at the first step, to find
the start face (so it asks for ``observation_mode="state"``). Its clock lives in SB3's
recurrent ``state``: ``(start_face (n_envs,), step (n_envs,))``.

Our clamp of the cable range (the paper's agent clamp, rest lengths 0.59-0.88 m) is too short
for the face's cable alone to tip the robot, so each flop also contracts one helper cable
(:data:`HELPER_MOTORS`). The timing was tuned by hand in the simulator
(see :data:`DEFAULT_TIMING`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.superball.env import CONTROL_DT
from envs.superball.geometry import N_ACTUATED
from sb3_mdgps.baselines.base import (
    OPEN_LOOP_ENV_KWARGS,
    AgentState,
)
from sb3_mdgps.baselines.faces import RING_FACE_MOTORS, face_clock


@dataclass(frozen=True)
class GaitTiming:
    """Timetable of one flop, in seconds and normalised actions ([-1, 1], +1 = contracted).

    For ``contract_s`` the face's cable and its helper are commanded to ``contract_action``
    (the motors reel in at their speed limit and then hold); for the following ``relax_s``
    every cable is at ``relaxed_action`` while the robot tips, lands and settles; then the
    next ring face starts.
    """

    contract_s: float
    relax_s: float
    contract_action: float = 1.0
    relaxed_action: float = -1.0

    def __post_init__(self) -> None:
        for name in ("contract_s", "relax_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= CONTROL_DT):
                raise ValueError(f"{name} must be at least one control step (0.1 s), got {value}")
        for name in ("contract_action", "relaxed_action"):
            value = getattr(self, name)
            if not -1.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [-1, 1], got {value}")

    @property
    def contract_steps(self) -> int:
        return round(self.contract_s / CONTROL_DT)

    @property
    def period_steps(self) -> int:
        return self.contract_steps + round(self.relax_s / CONTROL_DT)


#: Per ring face, the one extra motor contracted together with the face's own cable. With the
#: paper's agent clamp (rest lengths 0.59-0.88 m) the face's cable alone cannot tip SUPERball;
#: of the 11 other motors, this one (a cable of a fully actuated face that meets the ground
#: face at one node) tips it onto the next ring face with the most progress along the heading
#: (searched in the simulator: benchmarks/tune_hand_engineered.py).
HELPER_MOTORS: np.ndarray = np.array([6, 10, 2, 0, 5, 9], dtype=np.int64)

#: Hand-tuned timing (benchmarks/tune_hand_engineered.py, results in benchmarks/results/):
#: the robot tips over as the cables relax, so a flop needs the full contraction first; the
#: normal robot's motors need ~1.5 s for it, the heavy robot's (half speed) more: contracting
#: for 1.5 s never flops the heavy robot, 2.0 s and more flop both. 2.5 s keeps a 1 s margin;
#: relaxing 0.5 s lets the robot land. One flop per 3 s: 7.0 m in 60 s from every ring face.
DEFAULT_TIMING = GaitTiming(contract_s=2.5, relax_s=0.5)


class PunctuatedRollingAgent:
    """Open-loop punctuated rolling over the ring faces, starting on the episode's face."""

    def __init__(self, timing: GaitTiming = DEFAULT_TIMING, helpers: bool = True) -> None:
        self.timing = timing
        self.helpers = helpers
        self.env_kwargs: dict[str, Any] = dict(OPEN_LOOP_ENV_KWARGS)

    def actions_at(self, start_face: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Actions (n, 12) of the timetable at control step ``step`` from ``start_face``."""
        start_face = np.asarray(start_face, dtype=np.int64)
        step = np.asarray(step, dtype=np.int64)
        flop, phase = np.divmod(step, self.timing.period_steps)
        face = (start_face + flop) % len(RING_FACE_MOTORS)
        actions = np.full((start_face.size, N_ACTUATED), self.timing.relaxed_action)
        pulling = phase < self.timing.contract_steps
        rows = np.flatnonzero(pulling)
        actions[rows, RING_FACE_MOTORS[face[pulling]]] = self.timing.contract_action
        if self.helpers:
            actions[rows, HELPER_MOTORS[face[pulling]]] = self.timing.contract_action
        return actions.astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        face, step, single = face_clock(observation, state, episode_start)
        actions = self.actions_at(face, step)
        return (actions[0] if single else actions), (face, step)
