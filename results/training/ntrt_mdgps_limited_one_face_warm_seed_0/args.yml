algo: mdgps
conf: null
device: cpu
env: SuperBall-v0
env_kwargs:
  initial_faces:
  - 0
eval_freq: 4500
eval_scenario: null
eval_seconds: 60.0
eval_seed: 0
eval_trials: 5
hyperparams:
  init_controllers: face0_controllers_seed0.zip
  n_envs: 1
log_folder: logs
n_timesteps: 22500
save_freq: 2250
seed: 0
threads: 1
variant: limited_warm
vec_env: dummy
verbose: 1
