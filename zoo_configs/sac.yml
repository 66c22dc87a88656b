# SAC (stable-baselines3) hyperparameters in rl-baselines3-zoo's format.
# Entries merge: default < <env id> < <env id>/<variant> (--variant) < command line.
# Each env entry is complete on its own (it names its policy), so the file also works in
# rl-baselines3-zoo, which reads the env's entry alone (docs/runner.md, "Hyperparameter search").

default:
  policy: MlpPolicy
  n_timesteps: !!float 1e6

# SuperBall-v0: tuned by the sac_cpu study of 60,000 steps a trial (32 trials counted: 21
# complete, 11 pruned; results/optimize/sac_cpu_SuperBall-v0_60k). Its trial 21, re-evaluated
# with the leading trials 22, 35 and 23 on 10 trials of 60 s from seed 100, rolls farthest:
# 25.14 +- 1.67 m after 60,000 steps (22.13, 21.11, 20.69 m; the untuned entry below has
# about 4 m there). Rewards are normalised (about 0.01 m a step, small against the entropy
# bonus); 8 gradient steps every 8 env steps.
SuperBall-v0:
  policy: MlpPolicy
  n_timesteps: !!float 1e6
  normalize: "dict(norm_obs=True, norm_reward=True, gamma=0.99)"
  buffer_size: 100000
  learning_starts: 20000
  batch_size: 256
  gamma: 0.995
  tau: 0.05
  learning_rate: 0.008258267377782477
  train_freq: 8
  gradient_steps: 8
  ent_coef: auto
  policy_kwargs: "dict(log_std_init=-2.872578055576426, net_arch=[256, 256])"
  env_kwargs:
    observation_mode: full

# The entry before tuning (rl-zoo-like defaults, the paper's 3 x 64 network, one gradient
# step per env step): the committed benchmark and Table I SAC runs before the study used it.
SuperBall-v0/untuned:
  buffer_size: 300000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_rate: !!float 3e-4
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU)"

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
