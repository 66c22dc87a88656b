# SAC (stable-baselines3) hyperparameters in rl-baselines3-zoo's format.
# Entries merge: default < <env id> < <env id>/<variant> (--variant) < command line.
# Each env entry is complete on its own (it names its policy), so the file also works in
# rl-baselines3-zoo, which reads the env's entry alone (docs/runner.md, "Hyperparameter search").

default:
  policy: MlpPolicy
  n_timesteps: !!float 1e6

# SuperBall-v0: rewards are normalised (they are about 0.01 m a step, small against the
# entropy bonus), 3 x 64 networks as the paper's policy, one gradient step per env step.
SuperBall-v0:
  policy: MlpPolicy
  n_timesteps: !!float 1e6
  normalize: "dict(norm_obs=True, norm_reward=True, gamma=0.99)"
  buffer_size: 300000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_rate: !!float 3e-4
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU)"
  env_kwargs:
    observation_mode: full

SuperBall-v0/limited:
  env_kwargs:
    observation_mode: limited

SuperBall-v0/state:
  env_kwargs:
    observation_mode: state

# Small budgets (a few thousand steps, as in the committed benchmark): learning starts
# after 500 steps instead of 1,000.
SuperBall-v0/quick:
  n_timesteps: 15000
  buffer_size: 50000
  learning_starts: 500

PointMass-v0:
  policy: MlpPolicy
  n_timesteps: 600
  buffer_size: 10000
  learning_starts: 100
  batch_size: 64
  policy_kwargs: "dict(net_arch=[32, 32])"
