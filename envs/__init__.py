"""Gymnasium environments of sb3-mdgps. Importing this package registers them."""

from gymnasium.envs.registration import register, registry

_ENVS = {
    "SuperBall-v0": ("envs.superball.env:SuperBallEnv", 600),
    "PointMass-v0": ("envs.point_mass:PointMassEnv", None),
    "PendulumBalance-v0": ("envs.control_suite:PendulumBalanceEnv", None),
    "CartPoleBalance-v0": ("envs.control_suite:CartPoleBalanceEnv", None),
    "BoundedIntegrator-v0": ("envs.control_suite:BoundedIntegratorEnv", None),
}

for _env_id, (_entry_point, _steps) in _ENVS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, max_episode_steps=_steps)
