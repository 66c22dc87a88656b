# Best trial of the study sac_cpu_SuperBall-v0: trial 22, 24.584 m (the last
# evaluation's mean distance: 3 trials of 60 s on normal, seed 0), after 60000 env steps;
# sac_cpu search space over zoo_configs/sac.yml; the study's trials: 21 complete, 11 pruned, 4 fail.
# Run folder: logs/optimize/sac_cpu_SuperBall-v0/trial_22/sac/SuperBall-v0_1
SuperBall-v0:
  batch_size: 256
  buffer_size: 100000
  ent_coef: auto
  env_kwargs:
    observation_mode: full
  gamma: 0.995
  gradient_steps: 1
  learning_rate: 0.009350435276644633
  learning_starts: 20000
  n_timesteps: 60000
  normalize: dict(norm_obs=True, norm_reward=True, gamma=0.99)
  policy: MlpPolicy
  policy_kwargs: dict(log_std_init=-3.198379547956568, net_arch=[256, 256])
  tau: 0.05
  train_freq: 1
