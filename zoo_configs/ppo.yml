# PPO (stable-baselines3) hyperparameters in rl-baselines3-zoo's format.
# Entries merge: default < <env id> < <env id>/<variant> (--variant) < command line.
# Each env entry is complete on its own (it names its policy), so the file also works in
# rl-baselines3-zoo, which reads the env's entry alone (docs/runner.md, "Hyperparameter search").

default:
  policy: MlpPolicy
  n_timesteps: !!float 1e6

# SuperBall-v0: 12 motor targets in [-1, 1], reward = metres rolled per 0.1-s step (about
# 0.01), 600-step episodes.  The continuous-control zoo settings with normalised observations
# and rewards and the paper's 3 x 64 network, SB3's initial action std of 1 (log std 0) and an
# entropy bonus of 0.01.  Random actuation rolls SUPERball backwards, and PPO only learns to
# roll forward if its exploration ever does: with log std -1 and no entropy bonus (this
# entry before) its stochastic policy never rolled forward once in 292,500 steps (3 seeds)
# and converged on standing still; with these two its training episodes roll from about
# 160,000-240,000 steps, it passes the hand-engineered gait at 397,000-522,000 and ends at
# 26.6-28.0 m after 1,000,000 (seeds 0-2; results/training/README.md, "PPO learns to stop
# rolling backwards").  Untuned otherwise: the 60,000-step study found nothing that
# rolls (results/optimize/ppo_SuperBall-v0_60k/README.md).
SuperBall-v0:
  policy: MlpPolicy
  n_timesteps: !!float 1e6
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=True, gamma=0.99)"
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.01
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=0.0, net_arch=dict(pi=[64, 64, 64], vf=[64, 64, 64]), activation_fn=nn.ReLU)"
  env_kwargs:
    observation_mode: full

SuperBall-v0/limited:
  env_kwargs:
    observation_mode: limited

SuperBall-v0/state:
  env_kwargs:
    observation_mode: state

# Small budgets (a few thousand steps, as in the committed benchmark): one env and short
# rollouts, so that PPO updates within the budget instead of overshooting it.
SuperBall-v0/quick:
  n_timesteps: 15000
  n_envs: 1
  n_steps: 500
  batch_size: 100

PointMass-v0:
  policy: MlpPolicy
  n_timesteps: 2048
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  policy_kwargs: "dict(net_arch=[32, 32], activation_fn=nn.Tanh)"
