algo: ppo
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
  ent_coef: 0.01
  policy_kwargs: dict(log_std_init=0.0, net_arch=dict(pi=[64, 64, 64], vf=[64, 64,
    64]), activation_fn=nn.ReLU)
log_folder: logs
n_timesteps: 1000000
save_freq: 25000
seed: 0
threads: 1
variant: null
vec_env: dummy
verbose: 1
