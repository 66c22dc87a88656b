"""The calls MDGPS makes into :mod:`sb3_mdgps.local` (dynamics fitting, C-step, Laplace cost
estimates), gathered in one place so the algorithm reads as the paper's Algorithm 2.

:func:`fit_task` and :func:`c_step_task` are one condition-segment's share of an iteration
(Algorithm 2, lines 11-14): everything they need travels in their task, so they run the same
in this process or on a worker (:mod:`sb3_mdgps.mdgps.workers`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    QuadraticCost,
    forward_pass,
    geometric_mean,
    kl_constrained_lqr,
    solve_kl_constrained_per_step,
)
from sb3_mdgps.mdgps.linearize import linearize_policy
from sb3_mdgps.mdgps.protocol import check_cost_output

#: Bounds of the per-iteration step-multiplier change (the reference's classic step rule).
NEW_MULT_BOUNDS = (0.1, 5.0)


def next_step_mult(
    step_mult: float, predicted: float, actual: float, bounds: tuple[float, float]
) -> float:
    """Classic step rule: fit a quadratic to the improvement predicted by the local model and
    the one measured, and move the step multiplier towards its optimum,
    new = predicted / (2 max(1e-4, predicted - actual)), clipped to [0.1, 5] per iteration
    and the result to ``bounds``.  Actual = predicted keeps growing the step; a worse cost
    than before (actual < 0) shrinks it.  Where either improvement is not finite (the
    fitted model's forward pass overflowed) nothing is measured and the step stays."""
    if not (math.isfinite(predicted) and math.isfinite(actual)):
        return float(step_mult)
    new_mult = predicted / (2.0 * max(1e-4, predicted - actual))
    new_mult = float(np.clip(new_mult, *NEW_MULT_BOUNDS))
    return float(np.clip(step_mult * new_mult, *bounds))


def expected_cost(
    policy: LinearGaussianPolicy, dynamics: LinearDynamics, cost: QuadraticCost
) -> float:
    """Laplace estimate of the expected total cost of ``policy`` under ``dynamics``: the
    quadratic cost model's expectation under the forward pass' Gaussian marginals; NaN where
    the forward pass overflows (a fitted closed loop that grows over the horizon), which the
    step rule reads as "not measured"."""
    with np.errstate(over="ignore", invalid="ignore"):
        mu, sigma = forward_pass(dynamics, policy)
    if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(sigma))):
        return math.nan
    return float(cost.expected(mu, sigma).sum())


def c_step(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    global_lin: LinearGaussianPolicy,
    step_kl: float,
    eta0: float | np.ndarray,
    discount: float = 1.0,
    per_step: bool = False,
) -> tuple[LinearGaussianPolicy, float | np.ndarray, float]:
    """KL-constrained LQR update of one local controller against the linearised global
    policy (Algorithm 2, line 13) with ``step_kl`` per time step: the bound is step_kl * T
    on the segment's total KL, or step_kl on each step's with ``per_step``.  Returns
    (controller, eta (a (T,) array with ``per_step``), total KL)."""
    if per_step:
        sol = solve_kl_constrained_per_step(
            dynamics, cost, global_lin, step_kl, eta0=eta0, discount=discount
        )
        return sol.policy, sol.eta, sol.kl
    return kl_constrained_lqr(
        dynamics, cost, global_lin, step_kl * dynamics.T, eta0=float(eta0), discount=discount
    )


def make_dynamics_prior(kwargs: dict[str, Any]) -> Any:
    """A fresh GMM prior for one condition-segment's dynamics."""
    from sb3_mdgps.local import GMMPrior

    return GMMPrior(**kwargs)


def fit_dynamics_with_prior(
    X: np.ndarray, U: np.ndarray, prior: Any, relative_regularization: float
) -> LinearDynamics:
    """Update ``prior`` with this iteration's transitions and fit the dynamics to X (N, T+1,
    dX), U (N, T, dU) under it, the [x; u] variances scaled by 1 + relative_regularization."""
    from sb3_mdgps.local import fit_dynamics

    prior.update(X, U)
    return fit_dynamics(X, U, prior=prior, relative_regularization=relative_regularization)


@dataclass
class FitTask:
    """One condition-segment's samples and dynamics prior (Algorithm 2, line 11)."""

    X: np.ndarray  # (N, T + 1, dX)
    U: np.ndarray  # (N, T, dU)
    prior: Any  # GMMPrior; the task updates (a copy of) it
    regularization: float  # relative ridge of the fit (MDGPS's dynamics_regularization)


@dataclass
class FitResult:
    """The cost expansion, the fitted dynamics and the updated prior of one task."""

    cost: QuadraticCost | None  # None from fit_and_c_step_task
    dynamics: LinearDynamics | None
    prior: Any
    sample_cost: np.ndarray  # (N,) each sample's total cost
    seconds: dict[str, float] = field(default_factory=dict)  # by phase ("cost", "prior", "fit")
    cpu_s: float = 0.0  # CPU seconds of the task in the process that ran it


def fit_task(env: gym.Env, task: FitTask) -> FitResult:
    """Expand the env's cost around each sample to second order (averaged over samples),
    update the prior with the transitions and fit the dynamics under it."""
    raw = env.unwrapped
    name = type(raw).__name__
    X, U = task.X, task.U
    T, dX, dU = U.shape[1], X.shape[2], U.shape[2]
    t0, cpu0 = time.perf_counter(), time.process_time()
    derivs = [check_cost_output(raw.cost(x[:T], u), T, dX, dU, name)
              for x, u in zip(X, U, strict=True)]
    stacked = [np.stack([d[j] for d in derivs]) for j in range(6)]
    cost = QuadraticCost.from_derivatives(X[:, :T], U, *stacked)
    t1 = time.perf_counter()
    task.prior.update(X, U)
    t2 = time.perf_counter()
    from sb3_mdgps.local import fit_dynamics

    dynamics = fit_dynamics(
        X, U, prior=task.prior, relative_regularization=task.regularization
    )
    t3 = time.perf_counter()
    return FitResult(cost, dynamics, task.prior, stacked[0].sum(axis=1),
                     {"cost": t1 - t0, "prior": t2 - t1, "fit": t3 - t2},
                     time.process_time() - cpu0)


@dataclass
class CStepTask:
    """What one condition-segment's C-step needs (Algorithm 2, lines 12-14): its samples'
    states, the global policy's actions there (as the fit uses them), its model, and the
    step rule's state from the last iteration."""

    X: np.ndarray  # (N, T, dX)
    policy_actions: np.ndarray  # (N, T, dU)
    action_var: np.ndarray  # (dU,) the global policy's action variance
    prior_strength: float  # of the policy linearisation
    dynamics: LinearDynamics | None  # None: filled in by fit_and_c_step_task
    cost: QuadraticCost | None
    sample_cost: np.ndarray | None  # (N,)
    on_policy: bool  # whether this iteration sampled the global policy
    prev: dict[str, Any] | None  # the last iteration's step-rule numbers (None: first)
    step_mult: float
    eta: float  # the C-step's dual variable, the last iteration's (its search starts there)
    base_kl_step: float
    step_rule: str  # "laplace" or "samples" (MDGPS's STEP_RULES)
    step_bounds: tuple[float, float]
    # the C-step's KL anchor: the geometric mean of the policy's linearisation (this weight)
    # and the last controller (the rest); 1: the paper's MDGPS, the controller unused
    policy_weight: float = 1.0
    controller: LinearGaussianPolicy | None = None


@dataclass
class CStepResult:
    """The new controller and what the S-step, the step rule and the log need of it."""

    controller: LinearGaussianPolicy
    eta: float
    kl: float
    step_mult: float
    policy_lin: LinearGaussianPolicy
    residual_var: np.ndarray  # (dU,) what the linearisation adds to the network's variance
    prev: dict[str, Any]  # the next iteration's step-rule numbers
    seconds: dict[str, float] = field(default_factory=dict)  # "linearisation", "c_step"
    cpu_s: float = 0.0  # CPU seconds of the task in the process that ran it


def adjusted_step_mult(task: CStepTask, laplace: float) -> float:
    """Classic step rule: compare the improvement the last C-step predicted with the one
    measured, under the new dynamics (Laplace estimates, ``step_rule="laplace"``) or in
    the sampled costs of the global policy (``"samples"``, once both iterations sampled
    it; before that the Laplace measure stands in)."""
    prev = task.prev
    if prev is None:
        return float(task.step_mult)
    actual = prev["laplace"] - laplace
    if task.step_rule == "samples" and prev.get("on_policy") and task.on_policy:
        actual = prev["sample_cost"] - float(np.mean(task.sample_cost))
    return next_step_mult(float(task.step_mult), predicted=prev["laplace"] - prev["predicted"],
                          actual=actual, bounds=task.step_bounds)


def c_step_task(env: gym.Env | None, task: CStepTask) -> CStepResult:
    """Linearise the global policy around the samples, adapt the step size and run the
    KL-constrained LQR update (``env`` is not used: the task carries everything)."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    pol_lin = linearize_policy(task.X, task.policy_actions, task.action_var, task.prior_strength)
    # What the linearisation adds to the network's own variance (the residual rule).
    residual_var = np.mean(np.diagonal(pol_lin.cov, axis1=1, axis2=2), axis=0) - task.action_var
    t1 = time.perf_counter()
    # Laplace estimate of the global policy's cost under this iteration's model.
    laplace = expected_cost(pol_lin, task.dynamics, task.cost)
    step_mult = adjusted_step_mult(task, laplace)
    anchor = pol_lin
    if task.policy_weight < 1.0:
        if task.controller is None:
            raise ValueError("a C-step anchored partly to the last controller needs it")
        anchor = geometric_mean(pol_lin, task.controller, task.policy_weight)
    ctrl, eta, kl = c_step(
        task.dynamics,
        task.cost,
        anchor,
        task.base_kl_step * step_mult,
        task.eta,
    )
    # What the next step rule needs of this iteration's model: two numbers, so the saved
    # training state does not carry the fitted dynamics and cost.
    prev = {
        "laplace": laplace,
        "predicted": expected_cost(ctrl, task.dynamics, task.cost),
        "sample_cost": float(np.mean(task.sample_cost)),
        "on_policy": task.on_policy,
    }
    t2 = time.perf_counter()
    return CStepResult(ctrl, eta, kl, step_mult, pol_lin, residual_var, prev,
                       {"linearisation": t1 - t0, "c_step": t2 - t1},
                       time.process_time() - cpu0)


def fit_and_c_step_task(
    env: gym.Env, tasks: tuple[FitTask, CStepTask]
) -> tuple[FitResult, CStepResult]:
    """:func:`fit_task`, then :func:`c_step_task` on its model; the fitted dynamics and cost
    are not handed back (the S-step does not need them)."""
    fit = fit_task(env, tasks[0])
    cstep = c_step_task(env, dataclasses.replace(
        tasks[1], dynamics=fit.dynamics, cost=fit.cost, sample_cost=fit.sample_cost
    ))
    return dataclasses.replace(fit, cost=None, dynamics=None), cstep
