batch_size: 256
buffer_size: 100000
ent_coef: auto
env_kwargs:
  observation_mode: full
gamma: 0.995
gradient_steps: 8
learning_rate: 0.008258267377782477
learning_starts: 20000
n_timesteps: 292500
normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
policy: MlpPolicy
policy_kwargs: dict(log_std_init=-2.872578055576426, net_arch=[256, 256])
tau: 0.05
train_freq: 8
