# Best trial of the study sac_cpu_SuperBall-v0: trial 3, 2.613 m (the last
# evaluation's mean distance: 3 trials of 60 s on normal, seed 0), after 60000 env steps;
# sac_cpu search space over zoo_configs/sac.yml; the study's trials: 6 complete, 2 fail.
# Run folder: logs/optimize/sac_cpu_SuperBall-v0/trial_3/sac/SuperBall-v0_1
SuperBall-v0:
  batch_size: 256
  buffer_size: 1000000
  ent_coef: auto
  env_kwargs:
    observation_mode: full
  gamma: 0.9
  gradient_steps: 4
  learning_rate: 0.00027157318888599874
  learning_starts: 20000
  n_timesteps: 60000
  normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
  policy: MlpPolicy
  policy_kwargs: dict(log_std_init=-0.6300540197256503, net_arch=[64, 64])
  tau: 0.001
  train_freq: 4
