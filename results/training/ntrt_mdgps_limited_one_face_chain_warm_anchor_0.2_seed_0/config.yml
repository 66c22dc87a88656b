base_kl_step: 1.0
batch_size: 25
c_step_policy_weight: 0.2
dynamics_prior_kwargs:
  projection_dim: 16
dynamics_regularization: 0.1
env_kwargs:
  initial_faces:
  - 0
  observation_mode: limited
fit_applied_actions: true
init_controllers: one_face_chain_controllers.zip
init_var: 1.0
learning_rate: 0.001
max_step_mult: 10.0
min_policy_var: 0.0
min_step_mult: 1.0
n_samples: 15
n_segments: 6
n_timesteps: 67500
noise_smoothing: 2.0
on_policy_from: 1
policy: MlpPolicy
policy_kwargs: dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU, optimizer_class=th.optim.Adam)
policy_lr_decay: true
policy_prior_strength: 0.05
policy_train_steps: 5000
policy_var_rule: residual
s_step_history: 0
segment_delay: 0
segment_steps: 50
