"""The agent interface every controller of the evaluation harness implements.

An *agent* is anything with stable-baselines3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (actions, state)`` and, optionally, an
``env_kwargs`` mapping naming the environment options it needs (for example
``{"observation_mode": "state"}``).  The harness builds each trial's env from the scenario's
options plus the agent's; :func:`as_agent` gives an object without ``env_kwargs`` (a PPO, SAC
or MDGPS model as ``.load`` returns it) the options of :func:`model_env_kwargs`.

Open-loop controllers keep their clock in SB3's recurrent ``state`` (one row per env), never
in the object, so one agent serves any number of envs and a trial depends only on its inputs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from envs.superball.actions import motor_angles_to_action
from envs.superball.params import NORMAL, SuperBallParams
from envs.superball.sensors import OBSERVATION_DIMS
from envs.superball.state import MOTOR_POS, STATE_DIM

AgentState = tuple[np.ndarray, ...] | None

#: Env options of the open-loop baselines. They read the 96-D state once, at the first step,
#: to learn the start face and pose, and then ignore the sensors; having no input, they are
#: not subject to sensor noise (the paper reports N/A for them under added noise), so that
#: one reading is taken noise-free.
OPEN_LOOP_ENV_KWARGS: dict[str, Any] = {
    "observation_mode": "state",
    "obs_noise": 0.0,
    "obs_dropout": 0.0,
}


@runtime_checkable
class Agent(Protocol):
    """What the harness requires of a controller (SB3's ``predict`` plus env options)."""

    env_kwargs: Mapping[str, Any]

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]: ...


def batch_observation(observation: np.ndarray, dim: int | None = None) -> tuple[np.ndarray, bool]:
    """Return observations as a (n_envs, dim) array and whether the input was a single one."""
    obs = np.asarray(observation, dtype=np.float64)
    if obs.ndim not in (1, 2):
        raise ValueError(f"observation must be 1-D or (n_envs, dim), got shape {obs.shape}")
    single = obs.ndim == 1
    obs = np.atleast_2d(obs)
    if dim is not None and obs.shape[1] != dim:
        raise ValueError(
            f"this agent needs the {dim}-D observation (observation_mode='state'), "
            f"got {obs.shape[1]}-D"
        )
    return obs, single


def episode_starts(episode_start: np.ndarray | None, n_envs: int, state: AgentState) -> np.ndarray:
    """Boolean (n_envs,) mask of envs that begin an episode; ``state=None`` means all do."""
    if state is None:
        return np.ones(n_envs, dtype=bool)
    if episode_start is None:
        return np.zeros(n_envs, dtype=bool)
    starts = np.asarray(episode_start, dtype=bool).reshape(-1)
    if starts.shape[0] != n_envs:
        raise ValueError(f"episode_start has {starts.shape[0]} entries for {n_envs} envs")
    return starts


class ConstantAgent:
    """Outputs one fixed action whatever it observes (works on any env)."""

    def __init__(self, action: np.ndarray, env_kwargs: Mapping[str, Any] | None = None) -> None:
        self.action = np.asarray(action, dtype=np.float32).reshape(-1)
        self.env_kwargs: dict[str, Any] = dict(env_kwargs or {})

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        obs, single = batch_observation(observation)
        actions = np.broadcast_to(self.action, (obs.shape[0], self.action.size)).copy()
        return (actions[0] if single else actions), state


class DoNothingAgent:
    """Holds every SUPERball motor where the episode started it: the "no control" baseline.

    It reads the motor angles from the 96-D state at the first step (so it asks for
    :data:`OPEN_LOOP_ENV_KWARGS`) and commands them for the whole episode; angles outside the
    commandable range are clipped by the action mapping, as any command would be.
    """

    def __init__(self, params: SuperBallParams = NORMAL) -> None:
        self.params = params
        self.env_kwargs: dict[str, Any] = dict(OPEN_LOOP_ENV_KWARGS)

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        obs, single = batch_observation(observation, STATE_DIM)
        starts = episode_starts(episode_start, obs.shape[0], state)
        held = np.empty((obs.shape[0], MOTOR_POS.stop - MOTOR_POS.start))
        if state is not None:
            held[:] = state[0]
        held[starts] = np.clip(motor_angles_to_action(obs[starts, MOTOR_POS], self.params), -1, 1)
        actions = held.astype(np.float32)
        return (actions[0] if single else actions), (held,)


class SB3Agent:
    """A trained stable-baselines3 model with the env options it was trained with, seeing
    observations as in training: through ``obs_normalizer`` (SB3's ``VecNormalize``
    statistics, read without being updated) if the model was trained on normalised ones."""

    def __init__(
        self,
        model: Any,
        env_kwargs: Mapping[str, Any] | None = None,
        obs_normalizer: Any | None = None,
    ) -> None:
        if not callable(getattr(model, "predict", None)):
            raise TypeError(f"model {model!r} has no predict method")
        self.model = model
        self.env_kwargs: dict[str, Any] = dict(env_kwargs or {})
        self.obs_normalizer = obs_normalizer

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, AgentState]:
        if self.obs_normalizer is not None:
            # normalize_obs reads the running statistics without updating them
            observation = self.obs_normalizer.normalize_obs(observation)
        return self.model.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )


#: The env whose observation mode :func:`model_env_kwargs` reads off a model.
SUPERBALL_ID = "SuperBall-v0"


def model_env_kwargs(model: Any, env_id: str = SUPERBALL_ID) -> dict[str, Any]:
    """The env options a model without ``env_kwargs`` gets: none, except that on SuperBall-v0
    a model whose observation space fits exactly one ``observation_mode`` gets that mode (a
    space that fits none is an error naming the shapes)."""
    space = getattr(model, "observation_space", None)
    shape = getattr(space, "shape", None)
    if env_id != SUPERBALL_ID or shape is None:
        return {}
    shape = tuple(shape)
    fits = [mode for mode, dim in OBSERVATION_DIMS.items() if shape == (dim,)]
    if not fits:
        modes = ", ".join(f"{mode} ({dim},)" for mode, dim in OBSERVATION_DIMS.items())
        raise ValueError(
            f"{type(model).__name__}'s observation space has shape {shape}, which fits none of "
            f"{env_id}'s observation modes: {modes}"
        )
    return {"observation_mode": fits[0]} if len(fits) == 1 else {}


def check_agent(agent: object) -> Agent:
    """Return ``agent`` if it implements :class:`Agent`, else raise naming what is missing."""
    missing = [
        name
        for name, ok in (
            ("predict", callable(getattr(agent, "predict", None))),
            ("env_kwargs", isinstance(getattr(agent, "env_kwargs", None), Mapping)),
        )
        if not ok
    ]
    if missing:
        raise TypeError(f"{type(agent).__name__} is not an agent: missing {', '.join(missing)}")
    return agent  # type: ignore[return-value]


def as_agent(agent: object, env_id: str = SUPERBALL_ID) -> Agent:
    """``agent`` itself if it is an :class:`Agent`; an object with SB3's ``predict`` but no
    ``env_kwargs`` (a PPO/SAC/MDGPS model as ``.load`` returns it) wrapped in an
    :class:`SB3Agent` with the env options of :func:`model_env_kwargs`; else a ``TypeError``
    naming what is missing."""
    if callable(getattr(agent, "predict", None)) and not hasattr(agent, "env_kwargs"):
        return SB3Agent(agent, model_env_kwargs(agent, env_id))
    if not callable(getattr(agent, "predict", None)):
        raise TypeError(
            f"{type(agent).__name__} is not an agent: missing predict (an agent has SB3's "
            "predict and may name the env options it needs in env_kwargs)"
        )
    return check_agent(agent)
