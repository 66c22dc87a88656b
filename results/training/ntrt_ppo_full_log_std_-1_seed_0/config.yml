batch_size: 128
clip_range: 0.2
ent_coef: 0.0
env_kwargs:
  observation_mode: full
gae_lambda: 0.95
gamma: 0.99
learning_rate: 0.0003
max_grad_norm: 0.5
n_envs: 4
n_epochs: 10
n_steps: 512
n_timesteps: 292500
normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
policy: MlpPolicy
policy_kwargs: dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64, 64], vf=[64, 64,
  64]), activation_fn=nn.ReLU)
