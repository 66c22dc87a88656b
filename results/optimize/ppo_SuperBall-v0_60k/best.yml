# Best trial of the study ppo_SuperBall-v0: trial 1, -0.008 m (the last
# evaluation's mean distance: 3 trials of 60 s on normal, seed 0), after 60000 env steps;
# ppo search space over zoo_configs/ppo.yml; the study's trials: 27 complete, 4 pruned, 1 fail.
# Run folder: logs/optimize/ppo_SuperBall-v0/trial_1/ppo/SuperBall-v0_1
SuperBall-v0:
  batch_size: 128
  clip_range: 0.2
  ent_coef: 0.0008708428021564944
  env_kwargs:
    observation_mode: full
  gae_lambda: 0.9994826116398351
  gamma: 0.9981385083068699
  learning_rate: 1.543465442238688e-05
  max_grad_norm: 0.5552977058250728
  n_envs: 4
  n_epochs: 1
  n_steps: 256
  n_timesteps: 60000
  normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
  policy: MlpPolicy
  policy_kwargs: dict(log_std_init=-2.260169400425151, net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.ReLU)
