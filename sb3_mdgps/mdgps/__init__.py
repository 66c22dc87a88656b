"""MDGPS with sequential local policies as a stable-baselines3 algorithm (paper, Algorithm 2).

Usage, on any environment implementing :mod:`sb3_mdgps.mdgps.protocol`::

    from sb3_mdgps import MDGPS

    model = MDGPS("PointMass-v0", n_iterations=3, segment_steps=30, seed=0)
    model.learn()                    # the configured iterations
    model.learn(total_timesteps=10_000, reset_num_timesteps=False)  # or an env-step budget
    action, _ = model.predict(obs, deterministic=True)  # the global policy, on observations
    model.save("mdgps.zip")          # controllers, priors, step sizes, RNG, normaliser, Adam
    model = MDGPS.load("mdgps.zip", env=env)  # learn() continues as if uninterrupted
"""

from sb3_mdgps.mdgps.mdgps import MDGPS
from sb3_mdgps.mdgps.policies import MDGPSPolicy, MlpPolicy
from sb3_mdgps.mdgps.protocol import MDGPSEnv, ProtocolError, check_env_protocol

__all__ = ["MDGPS", "MDGPSEnv", "MDGPSPolicy", "MlpPolicy", "ProtocolError", "check_env_protocol"]
