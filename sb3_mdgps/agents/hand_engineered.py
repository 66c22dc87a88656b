"""The hand-engineered punctuated rolling gait (paper, Sec. III.A and Table I, last column).

SUPERball's basic locomotion strategy: contract the actuated cable of the current ground face,
which shrinks the base triangle until the robot tips onto the next face, hold, relax, and
repeat on the next face. The six ring faces of :data:`geometry.RING_FACES` each have exactly
one actuated edge and are listed in the order the robot rolls through them, so the gait is a
fixed timetable over that ring, entered at the face the episode starts on.

The controller is open loop except for one look at the 96-D state at the first step, to find
the start face (so it asks for ``observation_mode="state"``). Its clock lives in SB3's
recurrent ``state``: ``(start_face (n_envs,), step (n_envs,))``.

One cable a flop, as the paper describes the gait.  Within the paper's clamp of the learning
agent's commands (7.5-40 rad, rest lengths 0.59-0.88 m) the face's cable tips SUPERball on
flat ground (from every ring face at 40 rad, not at 35 rad) but not up the 0.1 rad slope.  So
the gait commands in NTRT's whole motor range (``command_range="motor"``, 0-45 rad): the
face's cable to 45 rad, every other cable relaxed to NTRT's 0 rad (0.95 m), which climbs
the slope too (benchmarks/results/hand_engineered_tuning.md).  The timing was tuned in the
simulator (see :data:`DEFAULT_TIMING`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.superball.actions import motor_angles_to_action
from envs.superball.env import CONTROL_DT
from envs.superball.geometry import N_ACTUATED
from envs.superball.params import NORMAL
from sb3_mdgps.agents.base import (
    OPEN_LOOP_ENV_KWARGS,
    AgentState,
)
from sb3_mdgps.agents.faces import RING_FACE_MOTORS, face_clock

#: The reset motor angle (7.5 rad) as an action of the motor range (0-45 rad): about -0.667.
RESET_ACTION: float = float(motor_angles_to_action(
    NORMAL.initial_motor_angle,
    NORMAL.replace(motor_min_angle=NORMAL.spool_min_angle, motor_max_angle=NORMAL.spool_max_angle),
))


@dataclass(frozen=True)
class GaitTiming:
    """Timetable of one flop, in seconds and normalised actions ([-1, 1], +1 = contracted).

    Actions are in the env's ``command_range="motor"`` (0-45 rad).  For ``contract_s`` the
    face's cable is commanded to ``contract_action`` (the motor reels in at its speed limit
    and then holds); for the following ``relax_s`` it goes back to ``relaxed_action`` while
    the robot tips, lands and settles; then the next ring face starts.  Every other cable
    stays at ``relaxed_action`` (default 0 rad).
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


#: Hand-tuned timing (benchmarks/tune_hand_engineered.py, results in benchmarks/results/).
DEFAULT_TIMING = GaitTiming(contract_s=2.5, relax_s=1.0)

#: The env options the gait runs with: the 96-D state (to find the start face), no noise,
#: NTRT's whole motor range.  No safe-action projection: the safe set lives in the agent's
#: command range; the gait's two settings (all at 0 rad: 60 N; one cable at 45 rad: 181 N)
#: are below the 250 N limit in the static tension model
#: (tests/evaluation/test_eval_baselines.py).
GAIT_ENV_KWARGS: dict[str, Any] = {**OPEN_LOOP_ENV_KWARGS, "command_range": "motor",
                                   "safe_actions": False}


class PunctuatedRollingAgent:
    """Open-loop punctuated rolling over the ring faces, starting on the episode's face."""

    def __init__(self, timing: GaitTiming = DEFAULT_TIMING) -> None:
        self.timing = timing
        self.env_kwargs: dict[str, Any] = dict(GAIT_ENV_KWARGS)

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
