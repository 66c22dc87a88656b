"""The agent library: the interface every controller of the harness implements, the
baselines of the paper's Table I (hand-engineered gait, do-nothing, open-loop replay) and
trained stable-baselines3 models (PPO, SAC, MDGPS) as agents, with their saved forms.

It builds on the environments (``envs``) alone; the harness and the Table I runner
(:mod:`sb3_mdgps.evaluation`) build on it.
"""

from sb3_mdgps.agents.base import (
    Agent,
    ConstantAgent,
    DoNothingAgent,
    SB3Agent,
    as_agent,
    check_agent,
    model_env_kwargs,
)
from sb3_mdgps.agents.faces import ground_ring_face
from sb3_mdgps.agents.hand_engineered import DEFAULT_TIMING, GaitTiming, PunctuatedRollingAgent
from sb3_mdgps.agents.open_loop import OpenLoopMeanAgent
from sb3_mdgps.agents.sb3 import (
    load_policy_agent,
    load_sb3_agent,
    load_vecnormalize,
    save_policy_agent,
    save_sb3_agent,
    train_sb3,
)

__all__ = [
    "Agent",
    "ConstantAgent",
    "DoNothingAgent",
    "SB3Agent",
    "as_agent",
    "check_agent",
    "model_env_kwargs",
    "ground_ring_face",
    "GaitTiming",
    "DEFAULT_TIMING",
    "PunctuatedRollingAgent",
    "OpenLoopMeanAgent",
    "train_sb3",
    "save_sb3_agent",
    "load_sb3_agent",
    "save_policy_agent",
    "load_policy_agent",
    "load_vecnormalize",
]
