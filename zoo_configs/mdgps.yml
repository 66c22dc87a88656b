# MDGPS (sb3_mdgps.MDGPS) hyperparameters in rl-baselines3-zoo's format.
# Entries merge: default < <env id> < <env id>/<variant> (--variant) < command line.
# Each env entry is complete on its own (it names its policy), so the file also works in
# rl-baselines3-zoo, which reads the env's entry alone (docs/runner.md, "Hyperparameter search").
# MDGPS samples through the gymnasium envs themselves: normalize must be false (the global
# policy normalises its own inputs, frozen after the first S-step).  n_envs: N runs each
# iteration's samples, dynamics fits and C-steps on N worker processes, one env each, with
# the same result for every N (sb3_mdgps/mdgps/workers.py); 1 runs them in this process.

default:
  policy: MlpPolicy
  n_timesteps: !!float 1e5

# The paper's SUPERball schedule (Sec. V, and its code's 2-segment configuration): 6 ring
# faces x 2 sequential 5-s segments (T = 50 steps of 0.1 s), 15 samples per condition and
# iteration, KL step 1.0, on-policy sampling from iteration 1, global policy 3 x 64 ReLU.
# Segment 2 starts after 5 iterations, so 35 iterations sample
# 5 x (6 x 15 x 50) + 30 x (6 x 15 x 100) = 292,500 env steps.
SuperBall-v0:
  policy: MlpPolicy
  n_timesteps: 292500
  n_samples: 15
  segment_steps: 50
  n_segments: 2
  segment_delay: 5
  on_policy_from: 1
  init_var: 1.0
  base_kl_step: 1.0
  # floor 1, not the paper code's 0.1: the fitted model over-promises on the linear cost and a
  # 0.1 floor stalls six faces (benchmarks/results/mdgps_step_floor.json: -0.10 m vs 5.91 m)
  min_step_mult: 1.0
  max_step_mult: 10.0
  # Two departures from the paper's code that stopped the collapse after ~15 iterations (seeds
  # 0 and 1; seed 2 still declined after 76,500 steps)
  # (sb3_mdgps/mdgps/mdgps.py, POLICY_VAR_RULES and DEFAULT_POLICY_PRIOR_STRENGTH): the
  # policy's variance is set without the linearisation's residual, which the paper's rule
  # handed on every iteration (1.0 -> 2.4 by 148,500 steps), and the linearisation's prior
  # is weak, so it follows the network's own actions (miss 0.08 instead of 0.26).
  policy_var_rule: residual
  policy_prior_strength: 0.05
  # A third: the linearisation and the S-step fit the actions clipped to [-1, 1], as the env
  # applies them (MDGPS's default fit_applied_actions).  Fitted to the network's unclipped
  # actions (outside the bounds at half the samples) the fitted closed loop grew 1.13-1.30x per
  # step and the C-step spent its budget on each segment's first second; best models of
  # seeds 0-2 roll 14.7 m on Table I's trials instead of 12.5 m (docs/history.md).
  fit_applied_actions: true
  # A fourth: each S-step decays its learning rate linearly to 0 (MDGPS's default
  # policy_lr_decay).  At the paper's constant 1e-3 with batches of 25 the network handed on is
  # the last noisy minibatch step's, and seed 0's 60-s distance swung between 5 and 14 m from
  # one iteration to the next; decayed, its best model rolls 16.6 m on Table I's trials.
  policy_lr_decay: true
  # The dynamics fit's ridge, 0.1 of each [x; u] variance (MDGPS's default is the paper code's
  # 0): with 15 samples of a 96-D state and no ridge the fitted transitions grow 1.35x a step
  # and the model's expected cost misses the sampled one 6x (sb3_mdgps/mdgps/mdgps.py,
  # DEFAULT_DYNAMICS_REGULARIZATION).
  dynamics_regularization: 0.1
  # No floor under the global policy's action variance (MDGPS's default is 0.1, for tasks
  # whose variance collapses; SuperBall's stays near 1 without one: sb3_mdgps/mdgps/mdgps.py,
  # DEFAULT_MIN_POLICY_VAR).
  min_policy_var: 0.0
  # The S-step on the current iteration's samples only, as the paper's code (MDGPS's default
  # also keeps the previous iteration's, sb3_mdgps/mdgps/mdgps.py, DEFAULT_S_STEP_HISTORY).
  # With the history and Adam the network, zeroed by the first S-step as in every run with
  # Adam, never revives (0.008 m after 22 iterations); with AdamW too, seeds 0 and 1 roll
  # 10.5 and 12.0 m on Table I's normal trials instead of 19.1 and 19.0 (docs/mdgps.md).
  s_step_history: 0
  noise_smoothing: 2.0
  policy_train_steps: 5000
  batch_size: 25
  learning_rate: !!float 1e-3
  # The paper code's optimiser, Adam with the weight decay added to the gradient (MDGPS's
  # default is AdamW, sb3_mdgps/mdgps/policies.py, DEFAULT_OPTIMIZER_CLASS, measured on the
  # control suite); every SuperBall result in results/ was trained with it.
  policy_kwargs: "dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU, optimizer_class=th.optim.Adam)"
  # The GMM prior clusters on the 16 leading principal components of the 204-D tuples: one
  # round of prior, fits and KL-LQR for all 12 conditions takes 3.9 s instead of 20 s
  # (benchmarks/results/bench_local.json) at a slightly higher held-out error (0.030 vs 0.025).
  dynamics_prior_kwargs:
    projection_dim: 16
  env_kwargs:
    observation_mode: full

# Limited observation (12 end-cap accelerometers, Table I column 2): the global policy is
# the same network on the 12-D input; the local controllers still act on the full state.
SuperBall-v0/limited:
  env_kwargs:
    observation_mode: limited

# The paper's code's accelerometer run: the limited observation, warm-started from a finished
# full-observation run's local controllers (they act on the 96-D state), which iteration 0
# samples; 50 iterations, 30,000 S-step minibatches.  Name the source on the command line:
#   -params init_controllers:logs/mdgps/SuperBall-v0_1   (a run folder or a saved model)
# 50 iterations sample 5 x 4,500 + 45 x 9,000 = 427,500 env steps.
SuperBall-v0/limited_warm:
  n_timesteps: 427500
  policy_train_steps: 30000
  env_kwargs:
    observation_mode: limited

# limited_warm with domain randomisation (ours; the paper trained on one robot): every reset
# draws the robot's masses, stiffnesses, damping, motor speed and lag, friction, accelerometer
# filter and sensor noise from the ranges around the training robot in
# envs/superball/randomisation.py (DEFAULT_RANGES, wide enough to hold the hardware stand-in's
# figures).  The safe set stays the training robot's.  Same budget and warm start as
# limited_warm: name the full-observation run on the command line,
#   -params init_controllers:logs/mdgps/SuperBall-v0_1
SuperBall-v0/limited_warm_dr:
  n_timesteps: 427500
  policy_train_steps: 30000
  env_kwargs:
    observation_mode: limited
    domain_randomisation: true

# limited_warm with only what the hardware stand-in adds that a simulator leaves out
# randomised: the motors' lag (0-0.3 s, the stand-in's 0.2 s inside) and the accelerometer
# filter (0-0.15 s, the stand-in's 0.1 s inside); the robot itself stays the training one
# (results/transfer/README.md: seed 0 at 15 iterations rolls 21.72 m on Table I's normal
# trials against the plain run's 21.39, and as far on the stand-in, 41.57 against 41.56 m).
SuperBall-v0/limited_warm_dr_lag:
  n_timesteps: 427500
  policy_train_steps: 30000
  env_kwargs:
    observation_mode: limited
    domain_randomisation:
      motor_lag: [0.0, 0.3]
      accel_filter: [0.0, 0.15]

# limited_warm with a failed end cap in half the episodes (ours; the paper trained without
# failures): each reset fails one end cap, drawn uniformly, with probability 0.5 (its
# accelerometer frozen, its motor holding its reset angle; envs/superball/randomisation.py,
# FAILURE_PARAMETER).  The robot itself stays the training one.  Trained without, the limited
# policy stops whichever end cap fails (README, "End-cap failure").  Same budget and warm
# start as limited_warm.
SuperBall-v0/limited_warm_failures:
  n_timesteps: 427500
  policy_train_steps: 30000
  env_kwargs:
    observation_mode: limited
    domain_randomisation: {end_cap_failure: [0.5, 0.5]}

# The paper's one-state policy (Table I column 3): limited observation, trained from ring face
# 0 alone with a longer chain of six sequential 5-s segments (30 s), each starting 3
# iterations after the one before: 35 iterations sample
# 3 x 750 x (1 + 2 + 3 + 4 + 5) + 20 x 4,500 = 123,750 env steps.
SuperBall-v0/limited_one_face:
  n_timesteps: 123750
  n_segments: 6
  segment_delay: 3
  env_kwargs:
    observation_mode: limited
    initial_faces: [0]

# The global policy on the 96-D state itself (no sensor model).
SuperBall-v0/state:
  env_kwargs:
    observation_mode: state

# Small budget for quick runs on a laptop: 1 segment, 5 samples per face (1,500 steps an
# iteration), shorter S-steps.
SuperBall-v0/quick:
  n_timesteps: 15000
  n_samples: 5
  n_segments: 1
  policy_train_steps: 1000

# The toy point mass: exact LQR solution known (envs/point_mass.py).
PointMass-v0:
  policy: MlpPolicy
  n_timesteps: 2400
  n_samples: 3
  segment_steps: 20
  n_segments: 1
  policy_train_steps: 200
  policy_kwargs: "dict(net_arch=[32, 32], activation_fn=nn.Tanh)"
