"""The KL-constrained LQR update under a bound on each step's KL (one η_t per step)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from local_systems import random_cost, random_dynamics, random_spd, unstable_loop_linear_cost

from sb3_mdgps.local import (
    LinearGaussianPolicy,
    QuadraticCost,
    backward_pass,
    forward_pass,
    policy_kl,
    solve_kl_constrained,
    solve_kl_constrained_per_step,
)
from sb3_mdgps.local.kl import reference_penalty

T, DX, DU = 20, 5, 2


def random_policy(rng: np.random.Generator) -> LinearGaussianPolicy:
    cov = np.stack([random_spd(rng, DU) for _ in range(T)])
    return LinearGaussianPolicy(
        0.3 * rng.standard_normal((T, DU, DX)), rng.standard_normal((T, DU)), cov
    )


def random_problem(seed: int, radius: float = 1.0):
    """(dynamics with state matrices of spectral radius ``radius``, convex cost, reference)."""
    rng = np.random.default_rng(seed)
    dyn = random_dynamics(rng, T, DX, DU, radius)
    return dyn, random_cost(rng, T, DX, DU), random_policy(rng)


def step_kl(dyn, reference, policy) -> np.ndarray:
    return policy_kl(policy, reference, *forward_pass(dyn, policy))


def expected_cost(dyn, cost, pol) -> float:
    return float(cost.expected(*forward_pass(dyn, pol)).sum())


def test_constant_eta_is_the_scaled_cost() -> None:
    """η_t = η at every step is the total-bound problem's pass on the cost divided by η."""
    dyn, cost, reference = random_problem(0, 1.1)
    term = reference_penalty(reference)
    for eta in (0.3, 7.0):
        scaled = backward_pass(dyn.Fm, dyn.fv, cost.Cm / eta, cost.cv / eta, term)
        per_step = backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, term, eta=np.full(T, eta))
        for a, b in zip(scaled, per_step, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_linear_cost_matches_the_closed_form() -> None:
    """With a cost linear in the state and no action cost the update keeps the reference's
    gains and shifts each offset by −Σ_π q_u,t / η_t, where q_u,t = Fu_tᵀ v_{t+1} and v is
    the cost-to-go gradient of the reference's closed loop (independent of η); each step's
    KL is ½ Δk_tᵀ P Δk_t, so η_t = sqrt(q_u,tᵀ Σ_π q_u,t / 2ε) meets the bound exactly."""
    rng = np.random.default_rng(1)
    Tn, eps = 30, 0.4
    dyn, cost, reference = unstable_loop_linear_cost(rng, Tn, 4, 2, 1.2)
    sol = solve_kl_constrained_per_step(dyn, cost, reference, eps, kl_tol=1e-6)
    assert sol.status == "converged" and sol.n_passes <= 3
    dX = dyn.dX
    v = np.zeros(dX)
    dk = np.empty((Tn, dyn.dU))
    for t in range(Tn - 1, -1, -1):
        Fx, Fu = dyn.Fx[t], dyn.Fu[t]
        qu = cost.cv[t, dX:] + Fu.T @ v
        dk[t] = -reference.cov[t] @ qu / sol.eta[t]
        if t < Tn - 1:  # the last action moves no cost: slack, eta at its floor
            np.testing.assert_allclose(
                sol.eta[t], np.sqrt(qu @ reference.cov[t] @ qu / (2 * eps)), rtol=1e-5
            )
        v = cost.cv[t, :dX] + Fx.T @ v + reference.K[t].T @ qu
    np.testing.assert_allclose(sol.policy.K, reference.K, atol=1e-8)
    np.testing.assert_allclose(sol.policy.k - reference.k, dk, rtol=1e-5, atol=1e-10)
    kl = step_kl(dyn, reference, sol.policy)
    np.testing.assert_allclose(kl[:-1], eps, rtol=1e-5)
    assert kl[-1] == pytest.approx(0.0, abs=1e-12) and sol.eta[-1] == pytest.approx(1e-8)


def test_every_step_gets_its_share_on_an_unstable_closed_loop() -> None:
    """Where the total bound puts > 90 % of the offset change on the first fifth of the
    horizon (test_local_kl), the per-step bound spends the same budget evenly."""
    rng = np.random.default_rng(12)
    Tn = 40
    dyn, cost, reference = unstable_loop_linear_cost(rng, Tn, 5, 2, 1.3)
    total = solve_kl_constrained(dyn, cost, reference, 5.0)
    per_step = solve_kl_constrained_per_step(dyn, cost, reference, 5.0 / Tn)
    assert per_step.status == "converged"
    kl_total = step_kl(dyn, reference, total.policy)
    kl_steps = step_kl(dyn, reference, per_step.policy)
    assert kl_total[: Tn // 5].sum() > 0.9 * kl_total.sum()
    assert np.all(np.abs(kl_steps[:-1] - 5.0 / Tn) <= 0.1 * 5.0 / Tn)
    assert kl_steps[-1] == pytest.approx(0.0, abs=1e-12)  # the last action moves no cost
    assert per_step.eta[-1] == pytest.approx(1e-8)  # slack at eta_min
    assert expected_cost(dyn, cost, per_step.policy) < expected_cost(dyn, cost, reference)


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_coupled_quadratic_cost_meets_every_bound_and_lowers_the_cost(seed: int) -> None:
    """A convex quadratic cost couples the steps (the gains change too); the damped
    fixed-point search still meets every step's bound, and a looser bound costs less."""
    dyn, cost, reference = random_problem(seed, 1.05)
    costs = []
    for eps in (0.01, 0.1, 1.0):
        sol = solve_kl_constrained_per_step(dyn, cost, reference, eps)
        assert sol.status == "converged"
        kl = step_kl(dyn, reference, sol.policy)
        assert np.all((np.abs(kl - eps) <= 0.1 * eps) | ((kl < eps) & (sol.eta <= 1e-8)))
        assert sol.kl == pytest.approx(kl.sum())
        costs.append(expected_cost(dyn, cost, sol.policy))
    assert costs[0] < expected_cost(dyn, cost, reference)
    assert np.all(np.diff(costs) < 0), costs


@pytest.mark.parametrize("bound", [0.05, 0.5])
def test_concave_cost_raises_eta_instead_of_crashing(bound: float) -> None:
    """Concave in u, small η leaves Quu indefinite: the search raises η there and returns a
    positive-definite solution within the bound that lowers the cost (out of passes, as
    KL jumps near the definiteness threshold, with a warning)."""
    rng = np.random.default_rng(7)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    Cm = -np.broadcast_to(np.eye(DX + DU), (T, DX + DU, DX + DU))
    cost = QuadraticCost(Cm, rng.standard_normal((T, DX + DU)), np.zeros(T))
    reference = LinearGaussianPolicy.constant(T, DX, DU, variance=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sol = solve_kl_constrained_per_step(dyn, cost, reference, bound, eta0=1e-6)
    assert sol.status in ("converged", "max_passes")
    assert np.all(np.linalg.eigvalsh(sol.policy.cov) > 0)
    assert np.all(step_kl(dyn, reference, sol.policy) <= 1.1 * bound)
    assert expected_cost(dyn, cost, sol.policy) < expected_cost(dyn, cost, reference)


def test_out_of_passes_warns_and_returns_the_closest_solution() -> None:
    dyn, cost, reference = random_problem(9)
    with pytest.warns(RuntimeWarning, match="after 2 passes"):
        sol = solve_kl_constrained_per_step(
            dyn, cost, reference, 0.2, eta0=1e-4, kl_tol=1e-9, max_passes=2
        )
    assert sol.status == "max_passes" and sol.eta.shape == (T,)
    assert sol.kl == pytest.approx(step_kl(dyn, reference, sol.policy).sum())


def test_bad_input_is_named() -> None:
    dyn, cost, reference = random_problem(10)
    with pytest.raises(ValueError, match="kl_bound"):
        solve_kl_constrained_per_step(dyn, cost, reference, 0.0)
    with pytest.raises(ValueError, match="eta0"):
        solve_kl_constrained_per_step(dyn, cost, reference, 1.0, eta0=-np.ones(T))
    with pytest.raises(ValueError, match="max_passes"):
        solve_kl_constrained_per_step(dyn, cost, reference, 1.0, max_passes=1)
    term = reference_penalty(reference)
    with pytest.raises(ValueError, match="eta must be 20 finite values"):
        backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, term, eta=np.ones(T - 1))
    with pytest.raises(ValueError, match="eta must be 20 finite values"):
        backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, term, eta=np.zeros(T))
    with pytest.raises(ValueError, match="pass kl_term"):
        backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, eta=np.ones(T))
