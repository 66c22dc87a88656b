algo: mdgps
conf: null
device: cpu
env: SuperBall-v0
env_kwargs: {}
eval_freq: 9000
eval_scenario: null
eval_seconds: 60.0
eval_seed: 0
eval_trials: 5
hyperparams:
  policy_kwargs: dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU)
log_folder: logs
n_timesteps: null
save_freq: 25000
seed: 1
threads: 1
variant: null
vec_env: dummy
verbose: 1
