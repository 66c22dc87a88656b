batch_size: 256
buffer_size: 300000
ent_coef: auto
env_kwargs:
  observation_mode: limited
gamma: 0.99
gradient_steps: 1
learning_rate: 0.0003
learning_starts: 1000
n_timesteps: 292500
normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
policy: MlpPolicy
policy_kwargs: dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU)
tau: 0.005
train_freq: 1
