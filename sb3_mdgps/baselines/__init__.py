"""Baseline controllers of the paper's Table I and the agent interface they share."""

from sb3_mdgps.baselines.base import (
    Agent,
    ConstantAgent,
    DoNothingAgent,
    SB3Agent,
    check_agent,
)
from sb3_mdgps.baselines.faces import ground_ring_face
from sb3_mdgps.baselines.hand_engineered import DEFAULT_TIMING, GaitTiming, PunctuatedRollingAgent
from sb3_mdgps.baselines.open_loop import OpenLoopMeanAgent, record_mean_actions
from sb3_mdgps.baselines.sb3 import load_sb3_agent, save_sb3_agent, train_sb3

__all__ = [
    "Agent",
    "ConstantAgent",
    "DoNothingAgent",
    "SB3Agent",
    "check_agent",
    "ground_ring_face",
    "GaitTiming",
    "DEFAULT_TIMING",
    "PunctuatedRollingAgent",
    "OpenLoopMeanAgent",
    "record_mean_actions",
    "train_sb3",
    "save_sb3_agent",
    "load_sb3_agent",
]
