"""MDGPS with sequential local policies as a stable-baselines3 algorithm (paper, Algorithm 2)."""

from sb3_mdgps.mdgps.mdgps import MDGPS
from sb3_mdgps.mdgps.policies import MDGPSPolicy, MlpPolicy
from sb3_mdgps.mdgps.protocol import MDGPSEnv, ProtocolError, check_env_protocol

__all__ = ["MDGPS", "MDGPSEnv", "MDGPSPolicy", "MlpPolicy", "ProtocolError", "check_env_protocol"]
