"""Mirror descent guided policy search with sequential local policies (paper, Algorithm 2).

Each iteration: sample every condition's active segments (local controllers first, the global
policy from ``on_policy_from`` on), fit time-varying linear dynamics with a GMM prior, expand
the cost, linearise the global policy around the samples, adapt the step size, update every
local controller by KL-constrained LQR against the linearised global policy (C-step), and fit
the global policy to the new controllers by precision-weighted supervised learning (S-step).
"""

from __future__ import annotations

import copy
import functools
import math
import os
import sys
import time
import zipfile
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import safe_mean
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

import sb3_mdgps.mdgps.local_ops as local_ops
from sb3_mdgps.local import LinearGaussianPolicy
from sb3_mdgps.mdgps.local_ops import NEW_MULT_BOUNDS, next_step_mult  # noqa: F401
from sb3_mdgps.mdgps.noise import smoothed_noise
from sb3_mdgps.mdgps.policies import MDGPSPolicy
from sb3_mdgps.mdgps.protocol import ProtocolError, describe_env
from sb3_mdgps.mdgps.sampling import (
    SampleActors,
    SampleTask,
    SegmentRollout,
    replay_steps,
    sample_task,
)
from sb3_mdgps.mdgps.supervised import train_global_policy
from sb3_mdgps.mdgps.warm_start import check_controllers, load_controllers
from sb3_mdgps.mdgps.workers import MDGPSVecEnv, run_tasks

SelfMDGPS = TypeVar("SelfMDGPS", bound="MDGPS")
Key = tuple[int, int]  # (condition, segment)

#: Ridge of each step's dynamics fit, in units of each [x; u] dimension's own variance
#: (``relative_regularization`` of :func:`sb3_mdgps.local.fit_dynamics`).  0 by default, as
#: the paper's code (its fit adds only an absolute 1e-6, as ours does too): a relative ridge
#: biases every fitted gain towards zero by about 1/(1 + r), which a regulator cannot afford.
#: On PointMass-v0 (exactly linear; 4 samples, 2 segments of 30 steps, seeds 0 and 1) the
#: global policy's worst start reaches 1.01-1.04x the LQR optimum from iteration 3 with 0,
#: but stays at 4.8-6.0x (seed 0) and drifts to 2.1x (seed 1) with 0.1
#: (benchmarks/mdgps_point_mass_ridge.py).  SuperBall-v0 needs
#: one (zoo_configs/mdgps.yml sets 0.1): face 0, 15 samples of 50 steps of a 96-D state,
#: zero-mean controller, with the absolute 1e-6 alone the fitted transitions have spectral
#: radius ~1.35 per step, their mean trajectory drifts up to 275 from the samples' mean and
#: the controller's own expected cost reads 295 against 47 sampled; with 0.1 the radius is
#: ~1.13, the drift 11 and the expected cost 38.
DEFAULT_DYNAMICS_REGULARIZATION = 0.0
#: Lower bound of the step multiplier.  The step rule compares the improvement the fitted
#: (linear) model predicts for the new controllers with the one then measured; on
#: SuperBall-v0 the model promises 2-10x what the next samples deliver (its linear cost lets
#: the LQR exploit model error), so the rule shrinks the step every iteration and, at the
#: paper's floor of 0.1, six faces x one segment stall (global policy -0.1 m in 60 s after 6
#: iterations); with the floor at 1 the same run rolls 5.9 m in 60 s on average.
DEFAULT_MIN_STEP_MULT = 1.0
#: Floor of the global policy's action variance after each S-step (``min_policy_var``), a
#: tenth of the default ``init_var``.  The C-step's KL bound lets each controller's mean move
#: by about sqrt(2 x KL per step) standard deviations of the linearised policy it is held to,
#: and once the means stop paying off it spends the whole budget shrinking the controllers'
#: variance instead (1 nat a step allows a factor ~6).  1 / mean precision hands that on, so
#: the policy's variance, and with it the size of the next C-step's moves, falls geometrically
#: and learning stalls short of the optimum.  On the control suite (seed 0, 12 iterations,
#: benchmarks/mdgps_suite.py) without a floor the variance reached 0.0001-0.0006 and the
#: worst start stalled at 15x the reference (pendulum) and 70-145x (cart-pole) with the step
#: multiplier held at 1 (mdgps_suite_adamw_max_step_mult_1.json), at 12-97x and 700-6,200x with
#: the default bounds (mdgps_suite_adamw.json); with the floor (and the multiplier at 1) the
#: pendulum is within 1.00-1.19x from iteration 13 to 40 and the cart-pole within 1.06-1.29x
#: from iteration 12 to 40 but for one iteration at 2.24x
#: (mdgps_suite_adamw_var_floor_0.1_max_step_mult_1_40it.json).
#: SuperBall-v0's variance stays near 1 without one (sb3_mdgps/mdgps/supervised.py,
#: policy_action_var); its zoo entry keeps 0.
DEFAULT_MIN_POLICY_VAR = 0.1
#: Upper bound of the step multiplier: 1, so by default (with :data:`DEFAULT_MIN_STEP_MULT`)
#: every C-step has the KL budget base_kl_step x T.  The classic rule multiplies the step by
#: up to 5 whenever the global policy's Laplace cost improves by at least what the C-step
#: predicted (cart-pole, seed 0, iteration 3: 2,157 against 1,624 predicted, so x5).  The
#: larger step moves the controllers, which act on the state, to actions the network cannot
#: follow at the on-policy samples (there, with Adam's coupled decay: at multiplier 5 the
#: S-step misses the controllers' actions by 7.5 N rms of a 12.7 N spread, at 1 by 2.6 of
#: 5.6), and the next measurement shrinks it again: on
#: CartPoleBalance-v0 the multipliers swing between 1 and 10 every few iterations and the worst
#: start between 1.1x and 2,600x the reference over iterations 10-40; held at 1 it stays within
#: 1.06-1.25x from iteration 12 to 40 but for one iteration at 2.24x, which
#: :data:`DEFAULT_S_STEP_HISTORY` removes
#: (benchmarks/results/mdgps_suite_adamw_var_floor_0.1_40it.json and
#: mdgps_suite_adamw_var_floor_0.1_max_step_mult_1_40it.json).  SuperBall-v0's zoo entry keeps
#: the paper code's 10.
DEFAULT_MAX_STEP_MULT = 1.0
#: Earlier iterations whose samples the S-step trains on beside the current ones
#: (``s_step_history``), each with the targets its own S-step had.  One iteration's on-policy
#: samples cover only the states the previous global policy visits, give or take its
#: exploration noise, and the network fitted to them may leave that tube once it acts
#: on its own.  CartPoleBalance-v0, seed 0, iteration 26 (benchmarks/mdgps_suite_excursion.py):
#: fitted to that iteration's samples alone the policy costs 2.24x the reference from its
#: mildest start; S-steps rerun on the same data with 10 other minibatch draws give 2.3-4.1x,
#: with 2x and 4x the minibatches 2.0-3.1x, with equal precisions 4.0-5.3x; with the previous
#: iteration's samples beside them 1.04-1.07x.  The paper's code trains on the current
#: samples only (0); SuperBall-v0's zoo entry keeps 0.
DEFAULT_S_STEP_HISTORY = 1
#: Measures of the actual improvement the step rule can use (``MDGPS(step_rule=...)``).
STEP_RULES = ("laplace", "samples")
#: How the S-step sets the global policy's action variance (``MDGPS(policy_var_rule=...)``,
#: :func:`sb3_mdgps.mdgps.supervised.policy_action_var`).  SuperBall-v0 with the paper's
#: schedule (docs/history.md, the earlier robot model): under "precision" the variance grew every
#: iteration (1.0 -> 1.8 by 112,500 steps, 2.4 by 148,500; actions in [-1, 1]) and the policy
#: collapsed after its best (10.5 m in 60 s, then 0.4 m); under "residual" it stays below 1.
POLICY_VAR_RULES = ("precision", "residual")
#: Strength of the linearisation's prior (pseudo-counts = strength x (dX + dU + 2), 110 on
#: SuperBall-v0).  The paper's code's policy prior (a GMM prior with m = 1, n0 about 1) is
#: worth about one sample, i.e. a strength of about 1/110 = 0.009 here: 0.05 is about 5.5
#: such samples, 1 about 110.  At 1, on SuperBall-v0's 15 samples of a 96-D state, the
#: prior's 110 pseudo-counts of one
#: time-invariant fit dominated each step's fit: the linearised policy missed the network's
#: own actions at the samples by 0.26 on average (0.84 for the worst condition-segment;
#: actions in [-1, 1]), and every S-step pulled the network towards that blur; at 0.05 the
#: miss is 0.08 (0.42) (the iteration-15 checkpoint's samples,
#: benchmarks/mdgps_linearisation.py).  With the "residual" variance rule beside it the
#: seed-0 and seed-1 runs no longer collapse (seed 2 still declines); either alone still
#: does (docs/history.md, "The MDGPS collapse").
DEFAULT_POLICY_PRIOR_STRENGTH = 0.05
#: Dynamics GMM prior of the paper's SUPERball runs: at most 40 clusters of at least 40
#: [x, u, x'] tuples, from the 20 most recent trajectories (``dynamics_prior_kwargs``
#: entries override these).
DEFAULT_DYNAMICS_PRIOR: dict[str, Any] = {
    "max_clusters": 40,
    "min_samples_per_cluster": 40,
    "max_samples": 20,
}
#: The parts of an iteration :attr:`MDGPS.last_timings` reports, in seconds: the wall time of
#: each round in this process ("sampling", "fits", "c_steps", "s_step", and "policy_actions":
#: the network at every sample, here; after iteration 0 the fits and C-steps are one round,
#: "fits"), and the summed seconds the tasks of the parallel
#: rounds spent in each phase ("task_" + cost expansion, prior, fit, linearisation, c_step),
#: on whichever worker ran them, and the CPU seconds of this process ("cpu_main").  Each
#: task's CPU seconds, round by round, are in :attr:`MDGPS.last_task_cpu`.
TIMING_KEYS = ("iteration", "sampling", "fits", "policy_actions", "c_steps", "s_step",
               "task_cost", "task_prior", "task_fit", "task_linearisation", "task_c_step",
               "cpu_main")
#: The rounds of tasks of an iteration (:attr:`MDGPS.last_task_cpu`).
TASK_ROUNDS = ("sampling", "fits", "c_steps")


def _geometric_mean(values: np.ndarray) -> float:
    """How η is logged over condition-segments: their multipliers span decades, so the
    arithmetic mean would be the largest one's."""
    return float(np.exp(np.mean(np.log(values))))


def _check_finite(name: str, value: Any, low: float, strict: bool = False) -> None:
    """A finite real number >= ``low`` (> with ``strict``): an infinite step, ridge or
    smoothing passes a plain comparison and then overflows or silently zeroes the gains."""
    ok = (
        not isinstance(value, (bool, np.bool_))
        and isinstance(value, (int, float, np.integer, np.floating))
        and math.isfinite(value)
        and (value > low if strict else value >= low)
    )
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {low:g}, "
                         f"got {value!r}")


def _is_policy_spec(policy: Any, aliases: dict[str, type[BasePolicy]]) -> bool:
    if isinstance(policy, str):
        return policy in aliases
    return isinstance(policy, type) and issubclass(policy, BasePolicy)


class MDGPS(BaseAlgorithm):
    """MDGPS with sequential local policies (Zhang et al., ICRA 2017, Algorithm 2).

    ``MDGPS(env)``, ``MDGPS("MlpPolicy", env)`` and keyword forms are all accepted; the
    environment must implement :mod:`sb3_mdgps.mdgps.protocol`.

    An iteration's samples, dynamics fits and C-steps run on the envs of the VecEnv: one
    after another in this process for a ``DummyVecEnv`` (a plain env), in parallel on the
    worker processes of an :class:`~sb3_mdgps.mdgps.workers.MDGPSVecEnv` (``n_envs`` > 1
    with an env id, or ``make_vec_env(env_id, n_envs=N, vec_env_cls=MDGPSVecEnv)``).  Seeds,
    noise and network outputs are decided here, so the run is the same for every number of
    workers (:mod:`sb3_mdgps.mdgps.workers`); a saved model may continue on another.

    :param policy: the global policy (``"MlpPolicy"``: 3 x 64 ReLU on the observation).
    :param env: environment, its registered id, or a ``DummyVecEnv`` / ``MDGPSVecEnv``.
    :param n_envs: with an env id: this many worker processes (an ``MDGPSVecEnv``), one
        env each; 1 samples in this process.
    :param n_iterations: iterations run by ``learn()`` without ``total_timesteps``.
    :param n_samples: samples per condition and iteration.
    :param segment_steps: T, steps per segment (paper: 50 of 0.1 s).
    :param n_segments: L, sequential segments per condition (paper: 2).
    :param segment_delay: iterations segment l-1 trains before segment l starts.
    :param on_policy_from: first iteration that samples the global policy instead of the
        local controllers (None: never).
    :param init_var: variance of the initial controllers u ~ N(0, init_var I).
    :param init_controllers: start from another run's local controllers instead (they act on
        the state, so a full-observation run's serve a limited-observation run): an MDGPS
        model, a path to a saved one or to a run folder holding one
        (:mod:`sb3_mdgps.mdgps.warm_start`).  The paper's code trained its accelerometer
        policy this way.  With ``on_policy_from`` >= 1 iteration 0 samples them.
    :param base_kl_step: KL bound per time step; epsilon = base_kl_step * step_mult * T.
    :param min_step_mult: lower bound of the step multiplier (paper's SUPERball code: 0.1;
        see :data:`DEFAULT_MIN_STEP_MULT`).
    :param max_step_mult: upper bound of the step multiplier
        (:data:`DEFAULT_MAX_STEP_MULT`; the paper's code: 10).
    :param step_rule: how the step rule measures the improvement it compares with the
        C-step's prediction: ``"laplace"`` (the paper's code: the global policy's Laplace cost
        estimate under the new fitted dynamics) or ``"samples"`` (the change in the mean
        sampled cost of the global policy, which the fitted model cannot inflate; only with
        on-policy sampling).
    :param c_step_policy_weight: what the C-step's KL bound holds each new controller to:
        1 (default) the global policy's linearisation, the paper's MDGPS (Algorithm 2, line
        13); w < 1 the geometric mean of that (weight w) and the controller's own last
        iteration (1 - w), so controllers the network cannot yet imitate keep their progress
        (ours; 0 is trajectory optimisation alone, the Table II code's constraint).
    :param noise_smoothing: sigma (steps) of the Gaussian filter on the exploration noise.
    :param policy_train_steps: S-step minibatch steps per iteration.
    :param batch_size: S-step minibatch size.
    :param learning_rate: S-step learning rate (Adam).
    :param policy_lr_decay: decay the learning rate linearly to 0 over each S-step's
        minibatch steps (the paper's code keeps it constant, ``False``), so the network an
        S-step hands on is not the last noisy minibatch step's: on SuperBall-v0 the 60-s
        distance of a constant-rate run swung between 5 and 14 m from one iteration to the
        next (docs/history.md, "The S-step's minibatch noise").
    :param policy_prior_strength: prior strength of the policy linearisation
        (:data:`DEFAULT_POLICY_PRIOR_STRENGTH`).
    :param dynamics_prior_kwargs: arguments of the dynamics' GMM prior
        (:class:`sb3_mdgps.local.GMMPrior`), over :data:`DEFAULT_DYNAMICS_PRIOR`.
    :param dynamics_regularization: ridge of each step's dynamics fit relative to each
        [x; u] variance (:data:`DEFAULT_DYNAMICS_REGULARIZATION`); 0 keeps only the fit's
        absolute 1e-6.
    :param clip_actions: clip sampled actions to the action space.
    :param fit_applied_actions: with ``clip_actions``, the policy's linearisation and the
        S-step's targets use actions clipped to the action space, the ones the environment
        runs (default; :meth:`_fit_actions`); False fits the network's unclipped actions.
    :param policy_var_rule: the global policy's action variance after each S-step:
        ``"residual"`` (default: 1 / diag of the controllers' mean precision less what the
        policy's linearisation adds to the network's variance, so the variance does not
        ratchet up; :func:`sb3_mdgps.mdgps.supervised.policy_action_var`) or
        ``"precision"`` (the paper's code: 1 / diag of the mean precision; see
        :data:`POLICY_VAR_RULES`).
    :param min_policy_var: floor of the global policy's action variance after each S-step,
        so on-policy samples keep exploring and the C-step's KL bound keeps room to move the
        controllers' means (:data:`DEFAULT_MIN_POLICY_VAR`; 0: none, the paper's code).
    :param s_step_history: the S-step also trains on the samples of this many earlier
        iterations, with the targets they had then (:data:`DEFAULT_S_STEP_HISTORY`; 0: the
        current samples only, the paper's code).
    :param policy_averaging: beta of an exponential average of the global policy's weights
        over iterations, ``avg = beta * avg + (1 - beta) * theta`` after each iteration's
        S-step (Polyak averaging; ours). The average is the deployed policy (:meth:`predict`,
        :attr:`deployed_policy`); sampling, linearisation and the S-step keep using the
        trained network, so training is unchanged. 0 (default, the paper): the trained
        network is deployed.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MDGPSPolicy}
    policy: MDGPSPolicy

    def __init__(
        self,
        policy: str | type[MDGPSPolicy] | GymEnv = "MlpPolicy",
        env: GymEnv | str | None = None,
        n_envs: int = 1,
        n_iterations: int = 35,
        n_samples: int = 15,
        segment_steps: int = 50,
        n_segments: int = 2,
        segment_delay: int = 5,
        on_policy_from: int | None = 1,
        init_var: float = 1.0,
        init_controllers: Any = None,
        base_kl_step: float = 1.0,
        min_step_mult: float = DEFAULT_MIN_STEP_MULT,
        max_step_mult: float = DEFAULT_MAX_STEP_MULT,
        step_rule: str = "laplace",
        c_step_policy_weight: float = 1.0,
        noise_smoothing: float = 2.0,
        policy_train_steps: int = 5000,
        batch_size: int = 25,
        learning_rate: float | Schedule = 1e-3,
        policy_lr_decay: bool = True,
        policy_prior_strength: float = DEFAULT_POLICY_PRIOR_STRENGTH,
        dynamics_prior_kwargs: dict[str, Any] | None = None,
        dynamics_regularization: float = DEFAULT_DYNAMICS_REGULARIZATION,
        clip_actions: bool = True,
        fit_applied_actions: bool = True,
        policy_var_rule: str = "residual",
        min_policy_var: float = DEFAULT_MIN_POLICY_VAR,
        s_step_history: int = DEFAULT_S_STEP_HISTORY,
        policy_averaging: float = 0.0,
        policy_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if env is None and not _is_policy_spec(policy, self.policy_aliases):
            policy, env = "MlpPolicy", policy  # MDGPS(env): the policy defaults to MlpPolicy
        env = _workers_env(env, n_envs)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            policy_kwargs=policy_kwargs,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            support_multi_env=True,
            seed=seed,
            supported_action_spaces=(gym.spaces.Box,),
        )
        for name, value, low in (
            ("n_iterations", n_iterations, 1),
            ("n_samples", n_samples, 1),
            ("segment_steps", segment_steps, 1),
            ("n_segments", n_segments, 1),
            ("segment_delay", segment_delay, 0),
            ("policy_train_steps", policy_train_steps, 0),
            ("batch_size", batch_size, 1),
            ("s_step_history", s_step_history, 0),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
        for name, value, low in (
            ("init_var", init_var, 0.0),
            ("base_kl_step", base_kl_step, 0.0),
            ("min_step_mult", min_step_mult, 0.0),
            ("policy_prior_strength", policy_prior_strength, 0.0),
        ):
            _check_finite(name, value, low, strict=True)
        _check_finite("dynamics_regularization", dynamics_regularization, 0.0)
        _check_finite("noise_smoothing", noise_smoothing, 0.0)
        _check_finite("max_step_mult", max_step_mult, float(min_step_mult))
        _check_finite("c_step_policy_weight", c_step_policy_weight, 0.0)
        if c_step_policy_weight > 1.0:
            raise ValueError("c_step_policy_weight must be in [0, 1], got "
                             f"{c_step_policy_weight!r}")
        _check_finite("policy_averaging", policy_averaging, 0.0)
        if policy_averaging >= 1.0:
            raise ValueError(f"policy_averaging must be in [0, 1), got {policy_averaging!r}")
        if not callable(learning_rate):
            _check_finite("learning_rate", learning_rate, 0.0, strict=True)
        for name, value in (("policy_lr_decay", policy_lr_decay), ("clip_actions", clip_actions),
                            ("fit_applied_actions", fit_applied_actions)):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {value!r}")
        if step_rule not in STEP_RULES:
            raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
        if step_rule == "samples" and on_policy_from is None:
            raise ValueError(
                "step_rule='samples' measures the global policy's sampled cost, so it needs "
                "on-policy sampling (on_policy_from=None given)"
            )
        if policy_var_rule not in POLICY_VAR_RULES:
            raise ValueError(
                f"policy_var_rule must be one of {POLICY_VAR_RULES}, got {policy_var_rule!r}"
            )
        if isinstance(min_policy_var, bool) or not (
            isinstance(min_policy_var, (int, float)) and 0.0 <= min_policy_var < np.inf
        ):
            raise ValueError(f"min_policy_var must be a finite float >= 0, got {min_policy_var!r}")
        if on_policy_from is not None and (
            isinstance(on_policy_from, bool)
            or not isinstance(on_policy_from, int)
            or on_policy_from < 0
        ):
            raise ValueError(f"on_policy_from must be None or an int >= 0, got {on_policy_from!r}")
        self.n_iterations = int(n_iterations)
        self.n_samples = int(n_samples)
        self.segment_steps = int(segment_steps)
        self.n_segments = int(n_segments)
        self.segment_delay = int(segment_delay)
        self.on_policy_from = on_policy_from
        self.init_var = float(init_var)
        # a path is kept (and saved) as given; a model or list is only read at set-up
        self.init_controllers = (os.fspath(init_controllers)
                                 if isinstance(init_controllers, (str, os.PathLike)) else None)
        self._init_controllers_source = init_controllers
        self.base_kl_step = float(base_kl_step)
        self.min_step_mult = float(min_step_mult)
        self.max_step_mult = float(max_step_mult)
        self.step_rule = str(step_rule)
        self.c_step_policy_weight = float(c_step_policy_weight)
        self.policy_averaging = float(policy_averaging)
        self.noise_smoothing = float(noise_smoothing)
        self.policy_train_steps = int(policy_train_steps)
        self.batch_size = int(batch_size)
        self.policy_lr_decay = bool(policy_lr_decay)
        self.policy_prior_strength = float(policy_prior_strength)
        self.dynamics_prior_kwargs = {**DEFAULT_DYNAMICS_PRIOR, **(dynamics_prior_kwargs or {})}
        self.dynamics_regularization = float(dynamics_regularization)
        self.clip_actions = bool(clip_actions)
        self.fit_applied_actions = bool(fit_applied_actions)
        self.policy_var_rule = str(policy_var_rule)
        self.min_policy_var = float(min_policy_var)
        self.s_step_history = int(s_step_history)
        # Training state, created by _setup_model unless restored by load().
        self._train_state: dict[str, Any] | None = None
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ set-up
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(
            self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs
        ).to(self.device)
        # the deployed average (policy_averaging > 0), filled after the first iteration; a
        # loaded model gets its saved weights into it
        self.averaged_policy: MDGPSPolicy | None = None
        if self.policy_averaging > 0.0:
            self.averaged_policy = self._acting_copy().to(self.device)
            self.averaged_policy.set_training_mode(False)
        if self._train_state is not None:
            # loaded: keep controllers, priors, step sizes and the RNG as saved
            if self.env is not None:
                self._check_conditions()
            return
        if self.env is None:
            raise ValueError("MDGPS needs an environment to set up its local controllers")
        C, dX = self._describe_envs()
        dU = int(np.prod(self.action_space.shape))
        L, T = self.n_segments, self.segment_steps
        if self._init_controllers_source is not None:
            controllers = check_controllers(load_controllers(self._init_controllers_source, MDGPS),
                                            C, L, T, dX, dU)
        else:
            controllers = [
                [LinearGaussianPolicy.constant(T, dX, dU, self.init_var) for _ in range(L)]
                for _ in range(C)
            ]
        self._train_state = {
            "iteration": 0,
            "dX": dX,
            "dU": dU,
            "n_conditions": int(C),
            "controllers": controllers,
            "dynamics_priors": [
                [local_ops.make_dynamics_prior(self.dynamics_prior_kwargs) for _ in range(L)]
                for _ in range(C)
            ],
            "step_mult": np.ones((C, L)),
            "eta": np.ones((C, L)),  # the C-step's dual variable per condition-segment
            "prev": [[None] * L for _ in range(C)],
            "rng": np.random.default_rng(self.seed),
            # (observations, targets, precisions) of the last s_step_history S-steps
            "s_step_history": [],
            # S-steps folded into the deployed average (policy_averaging > 0; saves from
            # before the option lack the key, hence the .get where it is read)
            "averaged_iterations": 0,
        }

    def _venv(self) -> VecEnv:
        """The VecEnv the tasks run on: a ``DummyVecEnv`` (here) or an ``MDGPSVecEnv``."""
        venv = self.env
        if venv is None:
            raise ValueError("MDGPS has no environment: pass one or call set_env(env) first")
        if not isinstance(venv, (DummyVecEnv, MDGPSVecEnv)):
            raise ProtocolError(
                f"MDGPS samples conditions through the gymnasium envs themselves and needs a "
                f"plain env, a DummyVecEnv or an MDGPSVecEnv (sb3_mdgps.mdgps.workers; "
                f"MDGPS(env_id, n_envs=N) builds one), got {type(venv).__name__}"
            )
        return venv

    def _run(self, fn: Any, payloads: list[Any], describe: Any) -> Any:
        """``fn(env, payload)`` for each payload, on the VecEnv's envs, results in order."""
        return run_tasks(self._venv(), fn, payloads, describe)

    def _describe_envs(self) -> tuple[int, int]:
        """(n_conditions, dX) of the envs, each protocol-checked and reset once (the first
        with the model's seed); envs that disagree are refused."""
        venv = self._venv()
        seeds = [self.seed] + [None] * (venv.num_envs - 1)
        found = list(self._run(describe_env, seeds, lambda j: f"checking env {j}"))
        if len(set(found)) > 1:
            raise ValueError(f"MDGPS's envs disagree on (n_conditions, state size): {found}")
        return found[0]

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``; the number of envs (workers) may differ from the model's."""
        if isinstance(env, VecEnv):
            self.n_envs = env.num_envs
        super().set_env(env, force_reset)
        if self._train_state is not None:
            self._check_conditions()

    def _check_conditions(self) -> None:
        """The env (given to ``set_env`` or ``load``) has the conditions the controllers
        were trained on."""
        n = self._describe_envs()[0]
        if n != self._state["n_conditions"]:
            raise ValueError(
                f"the new env has n_conditions={n}, the model was trained with "
                f"{self._state['n_conditions']}"
            )

    @classmethod
    def load(cls, path: Any, env: GymEnv | None = None, **kwargs: Any) -> MDGPS:  # type: ignore[override]
        """SB3's ``load``; a file that is not a whole MDGPS save (cut short while it was
        written, or another algorithm's) is a clear ``ValueError``, and an env with another
        number of conditions than the model's is refused."""
        try:
            model = super().load(path, env=env, **kwargs)
        except (zipfile.BadZipFile, EOFError, AssertionError, KeyError, ValueError) as exc:
            cut = not isinstance(exc, ValueError) or (
                isinstance(path, (str, os.PathLike)) and os.path.isfile(path)
                and not zipfile.is_zipfile(path)
            )
            if not cut:  # a ValueError of a whole file (spaces that do not match): as is
                raise
            raise ValueError(
                f"{path} is not a whole MDGPS save ({type(exc).__name__}: {exc}); a file cut "
                "short while it was written cannot be loaded"
            ) from exc
        if model._train_state is None:
            raise ValueError(f"{path} holds no MDGPS training state (another algorithm's save?)")
        return model

    def _excluded_save_params(self) -> list[str]:
        # the warm start's source (possibly a whole model) was read into the controllers
        return [*super()._excluded_save_params(), "_init_controllers_source"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        averaged = ["averaged_policy"] if self.averaged_policy is not None else []
        return ["policy", "policy.optimizer", *averaged], []

    # ------------------------------------------------------------------ deployment
    @property
    def deployed_policy(self) -> MDGPSPolicy:
        """The policy :meth:`predict` runs: the weights' exponential average with
        ``policy_averaging`` > 0 once an iteration has finished, else the trained network."""
        if self.averaged_policy is not None and self._state.get("averaged_iterations", 0):
            return self.averaged_policy
        return self.policy

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict`` with :attr:`deployed_policy`."""
        return self.deployed_policy.predict(observation, state, episode_start, deterministic)

    def _update_average(self) -> None:
        """avg = beta * avg + (1 - beta) * theta over the trained network's parameters and
        float buffers (the first iteration copies them)."""
        if self.averaged_policy is None:
            return
        first = self._state.get("averaged_iterations", 0) == 0
        beta = self.policy_averaging
        averaged = self.averaged_policy.state_dict()
        with th.no_grad():
            for name, value in self.policy.state_dict().items():
                if first or not value.is_floating_point():
                    averaged[name].copy_(value)
                else:
                    averaged[name].mul_(beta).add_(value, alpha=1.0 - beta)
        self._state["averaged_iterations"] = self._state.get("averaged_iterations", 0) + 1

    # ------------------------------------------------------------------ properties
    @property
    def iteration(self) -> int:
        """Number of completed MDGPS iterations."""
        return self._state["iteration"]

    @property
    def controllers(self) -> list[list[LinearGaussianPolicy]]:
        """Local controllers, indexed [condition][segment]."""
        return self._state["controllers"]

    @property
    def step_mult(self) -> np.ndarray:
        """Step multipliers (C, L)."""
        return self._state["step_mult"]

    @property
    def _state(self) -> dict[str, Any]:
        if self._train_state is None:
            raise RuntimeError("MDGPS is not set up (constructed with _init_setup_model=False)")
        return self._train_state

    def n_active_segments(self, iteration: int) -> int:
        """Segments sampled and trained at ``iteration``: l is active once l-1 has trained
        for ``segment_delay`` iterations."""
        if self.segment_delay == 0:
            return self.n_segments
        return min(self.n_segments, iteration // self.segment_delay + 1)

    def steps_per_iteration(self, iteration: int) -> int:
        """Environment steps sampled at ``iteration``."""
        C = self._state["n_conditions"]
        return C * self.n_samples * self.n_active_segments(iteration) * self.segment_steps

    def uses_global_policy(self, iteration: int) -> bool:
        """Whether ``iteration`` samples the global policy (else the local controllers)."""
        return self.on_policy_from is not None and iteration >= self.on_policy_from

    # ------------------------------------------------------------------ learning
    def learn(
        self: SelfMDGPS,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "MDGPS",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMDGPS:
        """Run ``n_iterations`` iterations, or (``total_timesteps`` given) iterations until
        that many environment steps were sampled in this call."""
        if total_timesteps is not None and (
            isinstance(total_timesteps, bool)
            or not isinstance(total_timesteps, (int, np.integer))
            or total_timesteps < 1
        ):
            raise ValueError(
                f"total_timesteps must be None or an int >= 1, got {total_timesteps!r}"
            )
        self._describe_envs()
        start_iter = self.iteration
        stop_iter = None
        if total_timesteps is None:
            stop_iter = start_iter + self.n_iterations
            total_timesteps = sum(self.steps_per_iteration(k) for k in range(start_iter, stop_iter))
        total_timesteps, callback = self._setup_learn(
            int(total_timesteps), callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        while (stop_iter is None and self.num_timesteps < total_timesteps) or (
            stop_iter is not None and self.iteration < stop_iter
        ):
            if not self._iterate(callback):
                break
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            if log_interval and self.iteration % log_interval == 0:
                self._dump_logs()
        callback.on_training_end()
        return self

    def _dump_logs(self) -> None:
        elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        fps = int((self.num_timesteps - self._num_timesteps_at_start) / elapsed)
        self.logger.record("time/iterations", self.iteration)
        if len(self.ep_info_buffer) > 0:
            self.logger.record(
                "rollout/ep_rew_mean", safe_mean([e["r"] for e in self.ep_info_buffer])
            )
            self.logger.record(
                "rollout/ep_len_mean", safe_mean([e["l"] for e in self.ep_info_buffer])
            )
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    def _make_step_hook(self, callback: BaseCallback) -> Any:
        def on_step(hook_locals: dict[str, Any]) -> bool:
            self.num_timesteps += 1
            callback.update_locals(hook_locals)
            return callback.on_step()

        return on_step

    def _acting_copy(self) -> MDGPSPolicy:
        """The global policy as the samplers get it: a CPU copy without its optimiser (the
        workers only act with it, and each sample's task carries it)."""
        optimizer = self.policy.optimizer
        try:
            del self.policy.optimizer
            policy = copy.deepcopy(self.policy).to("cpu")
        finally:
            self.policy.optimizer = optimizer
        return policy

    def _actors(self, c: int, L: int, on_policy: bool, std: np.ndarray) -> SampleActors:
        """The sampling policy: the global policy on the observation (on-policy; a CPU
        copy, so the samples are the same on every worker) or the local controllers of
        condition c on the full state, plus the given smoothed noise."""
        if on_policy:
            return SampleActors(policy=self._acting_copy(), std=std)
        return SampleActors(controllers=self._state["controllers"][c][:L])

    def _fit_actions(self, actions: np.ndarray) -> np.ndarray:
        """Actions as the linearisation and the S-step fit them: clipped to the action space
        where the sampler clips and ``fit_applied_actions`` is set, else unchanged.

        On SuperBall-v0 (actions in [-1, 1]) the network's mean actions had left the action
        space at 51-63 % of the samples (up to 13 in magnitude) by 148,500 steps.  Linearised
        unclipped, the policy's gains feed back actions the environment never applies, and
        the fitted closed loop Fx + Fu K grows by 1.13-1.30 per step, the model's cost-to-go
        gradient with it; linearised on the clipped actions it is 0.995-1.04, like the
        dynamics alone (0.94-1.00)."""
        if self.clip_actions and self.fit_applied_actions:
            return np.clip(actions, self.action_space.low, self.action_space.high)
        return actions

    def _collect(self, callback: BaseCallback) -> list[list[list[SegmentRollout]]] | None:
        """Samples [condition][segment][sample] of this iteration, None if stopped.

        Every sample's seed and noise are drawn first, in the serial order; the samples run
        on the envs (workers) and SB3's step callbacks are called here, sample by sample in
        that order, as they come back."""
        state = self._state
        k = state["iteration"]
        rng: np.random.Generator = state["rng"]
        C, N, T, dU = state["n_conditions"], self.n_samples, self.segment_steps, state["dU"]
        L = self.n_active_segments(k)
        bounds = (self.action_space.low, self.action_space.high) if self.clip_actions else None
        on_policy = self.uses_global_policy(k)
        std = np.sqrt(self.policy.action_var.cpu().numpy().astype(np.float64))
        hook = self._make_step_hook(callback)
        tasks: list[SampleTask] = []
        for c in range(C):
            actors = self._actors(c, L, on_policy, std)
            for _ in range(N):
                seed = int(rng.integers(2**31 - 1))
                noise = smoothed_noise(rng, (L, T, dU), self.noise_smoothing)
                tasks.append(SampleTask(c, seed, noise, actors, bounds))
        out: list[list[list[SegmentRollout]]] = [[[] for _ in range(L)] for _ in range(C)]
        results = self._run(
            sample_task, tasks, lambda j: f"sampling condition {j // N}, sample {j % N}"
        )
        try:
            for task, res in zip(tasks, results, strict=True):
                total_reward = 0.0
                for seg, roll in enumerate(res.segments):
                    if not replay_steps(roll, seg == L - 1, hook):
                        return None
                    out[task.condition][seg].append(roll)
                    total_reward += float(roll.rewards.sum())
                self.ep_info_buffer.extend([{"r": total_reward, "l": L * T, "t": res.seconds}])
                self._add_task_cpu("sampling", res.cpu_s)
        finally:
            results.close()  # stopped early: the tasks in flight finish, their results dropped
        return out

    def _iterate(self, callback: BaseCallback) -> bool:
        """One MDGPS iteration; False if a callback stopped it during sampling."""
        state = self._state
        k = state["iteration"]
        callback.on_rollout_start()
        # a stop inside the sampling goes back to here: the model is then the one at this
        # boundary exactly, and continues (from a checkpoint too) as an uninterrupted run
        start = (self.num_timesteps, state["rng"].bit_generator.state, list(self.ep_info_buffer))
        self.last_timings = dict.fromkeys(TIMING_KEYS, 0.0)
        self.last_task_cpu: dict[str, list[float]] = {r: [] for r in TASK_ROUNDS}
        t0, cpu0 = time.perf_counter(), time.process_time()
        samples = self._collect(callback)
        self.last_timings["sampling"] = time.perf_counter() - t0
        if samples is None:
            self.num_timesteps, state["rng"].bit_generator.state = start[0], start[1]
            self.ep_info_buffer.clear()
            self.ep_info_buffer.extend(start[2])
            return False
        callback.on_rollout_end()
        if k == 0:
            data = self._fit_models(samples)
            # Imitate the initial controllers first, so the linearisation is meaningful.
            self._s_step(data, state["controllers"], remember=False)
            stats = self._c_steps(data)
        else:
            data, stats = self._fit_and_c_steps(samples)
        loss = self._s_step(data, state["controllers"], remember=True)
        self._update_average()
        self.last_timings["iteration"] = time.perf_counter() - t0
        self.last_timings["cpu_main"] = time.process_time() - cpu0
        state["iteration"] = k + 1
        self._n_updates = state["iteration"]
        self._record_iteration(k, data, stats, loss)
        return True

    def _fit_models(self, samples: list[list[list[SegmentRollout]]]) -> dict[Key, dict[str, Any]]:
        """Stack each condition-segment's samples, expand the cost to second order (averaged
        over samples) and fit the dynamics under its GMM prior (one task each)."""
        t0 = time.perf_counter()
        keys, tasks, data = self._fit_tasks(samples)
        results = list(self._run(local_ops.fit_task, tasks, self._describe_task("fitting", keys)))
        for key, res in zip(keys, results, strict=True):
            self._commit_fit(key, res, data)
        self._add_seconds("fits", t0)
        return data

    def _fit_tasks(
        self, samples: list[list[list[SegmentRollout]]]
    ) -> tuple[list[Key], list[local_ops.FitTask], dict[Key, dict[str, Any]]]:
        state = self._state
        keys: list[Key] = []
        tasks: list[local_ops.FitTask] = []
        data: dict[Key, dict[str, Any]] = {}
        for c, per_segment in enumerate(samples):
            for seg, rolls in enumerate(per_segment):
                X = np.stack([r.X for r in rolls])  # (N, T+1, dX)
                U = np.stack([r.U for r in rolls])  # (N, T, dU)
                keys.append((c, seg))
                tasks.append(local_ops.FitTask(X, U, state["dynamics_priors"][c][seg],
                                               self.dynamics_regularization))
                data[c, seg] = {
                    "X": X,
                    "U": U,
                    "O": np.stack([r.O for r in rolls]),  # (N, T, *obs_shape)
                    "on_policy": self.uses_global_policy(state["iteration"]),
                    "distance": [r.last_info.get("distance") for r in rolls],
                }
        return keys, tasks, data

    @staticmethod
    def _describe_task(what: str, keys: list[Key]) -> Any:
        return lambda j: f"{what} condition {keys[j][0]}, segment {keys[j][1]}"

    def _commit_fit(self, key: Key, res: local_ops.FitResult, data: dict[Key, Any]) -> None:
        c, seg = key
        self._state["dynamics_priors"][c][seg] = res.prior
        data[key].update(cost=res.cost, dynamics=res.dynamics, sample_cost=res.sample_cost)
        self._add_task_seconds(res.seconds)

    def _fit_and_c_steps(
        self, samples: list[list[list[SegmentRollout]]]
    ) -> tuple[dict[Key, dict[str, Any]], dict[str, float]]:
        """:meth:`_fit_models` and :meth:`_c_steps` as one task per condition-segment (the
        global policy's actions at the samples are known once they are sampled, unless an
        S-step comes between, as at iteration 0): one round instead of two, and the fitted
        dynamics and cost stay where they were fitted."""
        t0 = time.perf_counter()
        keys, fits, data = self._fit_tasks(samples)
        var = self._policy_var()
        csteps = [self._c_step_task(key, data[key], var) for key in keys]
        self._add_seconds("policy_actions", t0)
        pairs = list(zip(fits, csteps, strict=True))
        results = list(self._run(local_ops.fit_and_c_step_task, pairs,
                                 self._describe_task("fitting and the C-step of", keys)))
        stats: dict[str, float] = {}
        for key, (fit, cstep) in zip(keys, results, strict=True):
            self._commit_fit(key, fit, data)
            self._commit_c_step(key, cstep, data, stats)
            self._add_task_cpu("fits", fit.cpu_s + cstep.cpu_s)
        self._add_seconds("fits", t0)
        return data, stats

    def _add_seconds(self, key: str, since: float) -> None:
        timings = getattr(self, "last_timings", None)
        if timings is not None:
            timings[key] += time.perf_counter() - since

    def _add_task_cpu(self, round_name: str, cpu_s: float) -> None:
        task_cpu = getattr(self, "last_task_cpu", None)
        if task_cpu is not None:
            task_cpu[round_name].append(cpu_s)

    def _add_task_seconds(self, seconds: dict[str, float]) -> None:
        timings = getattr(self, "last_timings", None)
        if timings is not None:
            for phase, value in seconds.items():
                timings[f"task_{phase}"] += value

    def _policy_var(self) -> np.ndarray:
        return self.policy.action_var.cpu().numpy().astype(np.float64)

    def _c_step_task(self, key: Key, d: dict[str, Any], var: np.ndarray) -> local_ops.CStepTask:
        """The C-step of condition-segment ``key``, with the network's actions at its
        samples computed here (the model's dynamics, cost and sample costs: ``d``'s, where
        fitted already, else filled in by :func:`~local_ops.fit_and_c_step_task`)."""
        state = self._state
        c, seg = key
        T, dU = self.segment_steps, state["dU"]
        N = len(d["X"])
        pol_u = self._fit_actions(
            self.policy.mean_actions_numpy(d["O"].reshape(N * T, *d["O"].shape[2:]))
        ).reshape(N, T, dU)
        d["policy_actions"] = pol_u
        return local_ops.CStepTask(
            X=d["X"][:, :T],
            policy_actions=pol_u,
            action_var=var,
            prior_strength=self.policy_prior_strength,
            dynamics=d.get("dynamics"),
            cost=d.get("cost"),
            sample_cost=d.get("sample_cost"),
            on_policy=d["on_policy"],
            prev=state["prev"][c][seg],
            step_mult=float(state["step_mult"][c, seg]),
            eta=float(state["eta"][c, seg]),
            base_kl_step=self.base_kl_step,
            step_rule=self.step_rule,
            step_bounds=(self.min_step_mult, self.max_step_mult),
            policy_weight=self.c_step_policy_weight,
            controller=state["controllers"][c][seg],
        )

    def _commit_c_step(
        self, key: Key, res: local_ops.CStepResult, data: dict[Key, Any], stats: dict[str, float]
    ) -> None:
        state = self._state
        c, seg = key
        d = data[key]
        d["policy_lin"], d["residual_var"] = res.policy_lin, res.residual_var
        state["step_mult"][c, seg] = res.step_mult
        state["eta"][c, seg] = res.eta
        state["controllers"][c][seg] = res.controller
        state["prev"][c][seg] = res.prev
        self._add_task_seconds(res.seconds)
        tag = f"c{c}_s{seg}"
        stats[f"train/kl_{tag}"] = res.kl
        stats[f"train/eta_{tag}"] = float(res.eta)
        stats[f"train/step_mult_{tag}"] = float(res.step_mult)
        stats[f"train/laplace_cost_{tag}"] = res.prev["laplace"]
        stats[f"train/predicted_cost_{tag}"] = res.prev["predicted"]

    def _c_steps(self, data: dict[Key, dict[str, Any]]) -> dict[str, float]:
        """Linearise the global policy, adapt the step size and run the KL-constrained LQR
        update of every trained condition-segment (Algorithm 2, lines 12-14).  The network's
        actions at the samples are computed here; the rest is one task per
        condition-segment."""
        t0 = time.perf_counter()
        var = self._policy_var()
        keys = sorted(data)
        tasks = [self._c_step_task(key, data[key], var) for key in keys]
        self._add_seconds("policy_actions", t0)
        t1 = time.perf_counter()
        results = list(self._run(local_ops.c_step_task, tasks,
                                 self._describe_task("the C-step of", keys)))
        stats: dict[str, float] = {}
        for key, res in zip(keys, results, strict=True):
            self._commit_c_step(key, res, data, stats)
            self._add_task_cpu("c_steps", res.cpu_s)
        self._add_seconds("c_steps", t1)
        return stats

    def _record_iteration(
        self, k: int, data: dict[Key, dict[str, Any]], stats: dict[str, float], loss: float
    ) -> None:
        """Per-iteration log: cost per condition, KL, eta, step multiplier, the Laplace cost
        estimates of the global policy and of the new controllers under the fitted model,
        policy loss, and the distance reported by the env at the end of each sample (if it
        reports one)."""
        C = self._state["n_conditions"]
        L = 1 + max(seg for _, seg in data)
        for c in range(C):
            cond_cost = sum(data[c, seg]["sample_cost"] for seg in range(L))
            self.logger.record(f"rollout/cost_c{c}", float(np.mean(cond_cost)))
        final = [v for c in range(C) for v in data[c, L - 1]["distance"] if v is not None]
        if final:
            self.logger.record("rollout/distance_mean", float(np.mean(final)))
            self.logger.record("rollout/distance_min", float(np.min(final)))
        for key, value in stats.items():
            self.logger.record(key, value)
        for name in ("kl", "laplace_cost", "predicted_cost"):
            values = [v for key, v in stats.items() if key.startswith(f"train/{name}_c")]
            self.logger.record(f"train/{name}_mean", float(np.mean(values)))
        eta = self._state["eta"][:, :L]
        self.logger.record("train/eta_mean", _geometric_mean(eta))
        self.logger.record("train/step_mult_mean", float(np.mean(self._state["step_mult"][:, :L])))
        self.logger.record("train/policy_loss", loss)
        self.logger.record("train/sampled_global_policy", int(self.uses_global_policy(k)))
        self.logger.record("train/active_segments", L)

    def _s_step(
        self,
        data: dict[Key, dict[str, Any]],
        controllers: list[list[LinearGaussianPolicy]],
        remember: bool = False,
    ) -> float:
        """Fit the global policy to the controllers' mean actions at all samples' states, and
        to the ``s_step_history`` earlier iterations' data; ``remember``: keep this one's."""
        t0 = time.perf_counter()
        current = self._s_step_data(data, controllers)
        kept = self._state.setdefault("s_step_history", [])
        history = kept[-self.s_step_history:] if self.s_step_history else []
        obs, mu, prec = (np.concatenate(parts) for parts in zip(*history, current, strict=True))
        if remember and self.s_step_history:
            self._state["s_step_history"] = [*history, current][-self.s_step_history:]
        loss = train_global_policy(
            self.policy,
            obs,
            mu,
            prec,
            np.ones(len(obs)),
            self.policy_train_steps,
            self.batch_size,
            self._state["rng"],
            residual_var=self._residual_var(data),
            min_var=self.min_policy_var,
            lr_decay=self.policy_lr_decay,
            var_precision=current[2],  # the variance follows this iteration's controllers
        )
        self._add_seconds("s_step", t0)
        return loss

    def _residual_var(self, data: dict[Key, dict[str, Any]]) -> np.ndarray | None:
        """The mean variance the policy's linearisations added (the "residual" rule's), or
        None: the "precision" rule, or no linearisation yet."""
        if self.policy_var_rule != "residual" or not all("residual_var" in d
                                                         for d in data.values()):
            return None
        return np.mean([d["residual_var"] for d in data.values()], axis=0)

    def _s_step_data(
        self, data: dict[Key, dict[str, Any]], controllers: list[list[LinearGaussianPolicy]]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The S-step's observations, targets (the controllers' mean actions, as
        :meth:`_fit_actions` fits them) and precisions at this iteration's samples."""
        T = self.segment_steps
        obs, mu, prec = [], [], []
        for (c, seg), d in sorted(data.items()):
            ctrl = controllers[c][seg]
            X = d["X"][:, :T]
            N = len(X)
            target = self._fit_actions(ctrl.mean_actions(X))
            mu.append(target.reshape(N * T, -1))
            prec.append(
                np.broadcast_to(ctrl.precision, (N, *ctrl.precision.shape)).reshape(
                    N * T, *ctrl.precision.shape[1:]
                )
            )
            obs.append(d["O"].reshape(N * T, *d["O"].shape[2:]))
        return np.concatenate(obs), np.concatenate(mu), np.concatenate(prec)

def _workers_env(env: Any, n_envs: int) -> Any:
    """``env`` as MDGPS's constructor hands it to SB3: with ``n_envs`` > 1, an env id becomes
    an :class:`MDGPSVecEnv` of that many workers."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
    if n_envs == 1:
        return env
    if isinstance(env, VecEnv):
        if env.num_envs != n_envs:
            raise ValueError(f"n_envs={n_envs} but the VecEnv given has {env.num_envs} envs")
        return env
    if not isinstance(env, str):
        raise ValueError(
            "n_envs > 1 needs the env's id (each worker makes its own), or pass "
            "make_vec_env(env_id, n_envs=N, vec_env_cls=MDGPSVecEnv) as env; got "
            f"{type(env).__name__}"
        )
    return MDGPSVecEnv([functools.partial(gym.make, env) for _ in range(int(n_envs))])
