algo: mdgps
conf: null
device: cpu
env: SuperBall-v0
env_kwargs:
  domain_randomisation:
    accel_filter:
    - 0.0
    - 0.15
    motor_lag:
    - 0.0
    - 0.3
eval_freq: 22500
eval_scenario: null
eval_seconds: 60.0
eval_seed: 0
eval_trials: 5
hyperparams:
  init_controllers: logs/mdgps/SuperBall-v0_1
  n_envs: 1
log_folder: logs
n_timesteps: 112500
save_freq: 11250
seed: 0
threads: 1
variant: limited_warm_dr
vec_env: dummy
verbose: 1
