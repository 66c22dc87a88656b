"""policy_kl and kl_constrained_lqr (issue 3, second and third proofs)."""

from __future__ import annotations

import numpy as np
import pytest
from local_systems import (
    random_cost,
    random_dynamics,
    random_matrix_with_radius,
    random_spd,
    unstable_loop_linear_cost,
)

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    NotPositiveDefiniteError,
    QuadraticCost,
    forward_pass,
    kl_constrained_lqr,
    kl_penalty,
    lqr,
    policy_kl,
    solve_kl_constrained,
)

T, DX, DU = 20, 5, 2


def random_policy(rng: np.random.Generator, scale: float = 0.3) -> LinearGaussianPolicy:
    cov = np.stack([random_spd(rng, DU) for _ in range(T)])
    return LinearGaussianPolicy(
        scale * rng.standard_normal((T, DU, DX)), rng.standard_normal((T, DU)), cov
    )


def expected_cost(dyn, cost, pol) -> float:
    return float(cost.expected(*forward_pass(dyn, pol)).sum())


def test_policy_kl_matches_monte_carlo() -> None:
    rng = np.random.default_rng(0)
    dyn = random_dynamics(rng, T, DX, DU, 0.9, noise=0.05)
    p, q = random_policy(rng), random_policy(rng)
    mu, sigma = forward_pass(dyn, p)
    kl = policy_kl(p, q, mu, sigma)
    n = 100_000
    for t in (0, 7, T - 1):
        x = rng.multivariate_normal(mu[t, :DX], sigma[t, :DX, :DX], size=n)
        u = p.act(t, x, rng=rng)

        def logpdf(pol, t=t, x=x, u=u):
            r = np.linalg.solve(pol.chol[t], (u - pol.mean(t, x)).T)
            return -0.5 * (r**2).sum(0) - 0.5 * pol.log_det_cov[t]

        mc = logpdf(p) - logpdf(q)
        assert abs(mc.mean() - kl[t]) < 4 * mc.std() / np.sqrt(n) + 1e-3
    assert np.allclose(policy_kl(p, p, mu, sigma), 0.0, atol=1e-10)
    # Only the state part of the marginals is used.
    assert np.allclose(policy_kl(p, q, mu[:, :DX], sigma[:, :DX, :DX]), kl)


def test_huge_bound_returns_lqr_solution() -> None:
    rng = np.random.default_rng(1)
    dyn = random_dynamics(rng, T, DX, DU, 1.1)
    cost = random_cost(rng, T, DX, DU)
    sol = solve_kl_constrained(dyn, cost, random_policy(rng), kl_bound=1e9)
    pol, eta, kl = sol.policy, sol.eta, sol.kl
    ref = lqr(dyn, cost)
    assert sol.status == "slack"
    assert eta == pytest.approx(1e-8)
    assert kl < 1e9
    assert np.linalg.norm(pol.K - ref.K) / np.linalg.norm(ref.K) < 1e-6
    assert np.linalg.norm(pol.k - ref.k) / np.linalg.norm(ref.k) < 1e-6


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_binding_bound_is_met_and_cost_decreases(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dyn = random_dynamics(rng, T, DX, DU, 1.05)
    cost = random_cost(rng, T, DX, DU)
    reference = random_policy(rng)
    costs, kls = [], []
    for bound in (0.05, 0.2, 1.0, 4.0, 16.0, 64.0):
        pol, eta, kl = kl_constrained_lqr(dyn, cost, reference, bound)
        assert abs(kl - bound) <= 0.1 * bound
        # The returned KL is the one of the returned policy under its own marginals.
        assert kl == pytest.approx(policy_kl(pol, reference, *forward_pass(dyn, pol)).sum())
        costs.append(expected_cost(dyn, cost, pol))
        kls.append(kl)
    assert np.all(np.diff(costs) < 0), costs
    assert costs[0] < expected_cost(dyn, cost, reference)


def test_warm_start_finds_the_same_solution() -> None:
    rng = np.random.default_rng(5)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    cost = random_cost(rng, T, DX, DU)
    reference = random_policy(rng)
    first = solve_kl_constrained(dyn, cost, reference, 2.0, kl_tol=0.01)
    assert first.status == "converged"
    for eta0 in (1e-6, 1e6):
        _, eta_b, kl_b = kl_constrained_lqr(dyn, cost, reference, 2.0, eta0=eta0, kl_tol=0.01)
        assert abs(kl_b - 2.0) <= 0.02
        assert eta_b == pytest.approx(first.eta, rel=0.05)
    # Starting at the answer costs one pass.
    again = solve_kl_constrained(dyn, cost, reference, 2.0, eta0=first.eta, kl_tol=0.01)
    assert again.n_passes == 1 and again.eta == first.eta


def test_linear_cost_gets_positive_definite_solution_through_eta() -> None:
    """A cost without any curvature (SUPERball's) has no LQR solution; the KL term makes it
    well posed, and the update still lowers the cost by the allowed amount."""
    rng = np.random.default_rng(6)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    cost = QuadraticCost(
        np.zeros((T, DX + DU, DX + DU)), rng.standard_normal((T, DX + DU)), np.zeros(T)
    )
    with pytest.raises(NotPositiveDefiniteError):
        lqr(dyn, cost)
    reference = LinearGaussianPolicy.constant(T, DX, DU, variance=0.5)
    for bound in (0.5, 5.0, 50.0):
        pol, eta, kl = kl_constrained_lqr(dyn, cost, reference, bound)
        assert np.all(np.linalg.eigvalsh(pol.cov) > 0)
        assert np.all(np.isfinite(pol.K)) and np.all(np.isfinite(pol.k))
        assert abs(kl - bound) <= 0.1 * bound
        assert 0 < eta < 1e16
        assert expected_cost(dyn, cost, pol) < expected_cost(dyn, cost, reference)


@pytest.mark.parametrize("bound", [0.5, 5.0, 500.0])
def test_concave_cost_raises_eta_instead_of_crashing(bound: float) -> None:
    """With a concave cost in u, small η gives a non-PD Quu; the search must step past it."""
    rng = np.random.default_rng(7)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    Cm = -np.broadcast_to(np.eye(DX + DU), (T, DX + DU, DX + DU))
    cost = QuadraticCost(Cm, rng.standard_normal((T, DX + DU)), np.zeros(T))
    reference = LinearGaussianPolicy.constant(T, DX, DU, variance=1.0)
    with pytest.raises(NotPositiveDefiniteError):
        lqr(dyn, cost)
    pol, eta, kl = kl_constrained_lqr(dyn, cost, reference, bound, eta0=1e-6)
    assert np.all(np.linalg.eigvalsh(pol.cov) > 0)
    assert abs(kl - bound) <= 0.1 * bound


def test_kl_constrained_lqr_rejects_bad_input() -> None:
    rng = np.random.default_rng(8)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    cost = random_cost(rng, T, DX, DU)
    with pytest.raises(ValueError, match="kl_bound must be a finite positive number, got -1"):
        kl_constrained_lqr(dyn, cost, random_policy(rng), -1.0)
    with pytest.raises(ValueError, match="reference has"):
        kl_constrained_lqr(dyn, cost, LinearGaussianPolicy.constant(T - 1, DX, DU), 1.0)


def textbook_backward(Fm, fv, Cm, cv):
    """Riccati recursion with V = Qxx − Qxu Quu⁻¹ Qux (the usual closed form)."""
    T, dX, _ = Fm.shape
    V, v = np.zeros((dX, dX)), np.zeros(dX)
    for t in reversed(range(T)):
        F = Fm[t]
        Q = Cm[t] + F.T @ V @ F
        Q = 0.5 * (Q + Q.T)
        q = cv[t] + F.T @ (V @ fv[t] + v)
        Quu, Qux = Q[dX:, dX:], Q[dX:, :dX]
        if np.linalg.eigvalsh(Quu)[0] <= 0:
            raise NotPositiveDefiniteError(t, float(np.linalg.eigvalsh(Quu)[0]))
        V = Q[:dX, :dX] - Qux.T @ np.linalg.solve(Quu, Qux)
        V = 0.5 * (V + V.T)
        v = q[:dX] - Qux.T @ np.linalg.solve(Quu, q[dX:])


def test_sharp_reference_on_unstable_closed_loop() -> None:
    """A near-deterministic reference whose closed loop is unstable (spectral radius ~1.6):
    the textbook value recursion cancels terms of size Σ_π⁻¹ and its round-off grows through
    the loop until Quu is indefinite, even at large η; the split form stays PSD."""
    rng = np.random.default_rng(0)
    Tn, dX, dU = 50, 6, 3
    Fx = random_matrix_with_radius(rng, dX, 1.0)
    Fu = rng.standard_normal((dX, dU))
    Kr = 0.3 * rng.standard_normal((dU, dX))
    assert 1.4 < np.max(np.abs(np.linalg.eigvals(Fx + Fu @ Kr))) < 1.8
    dyn = LinearDynamics(
        np.broadcast_to(np.hstack([Fx, Fu]), (Tn, dX, dX + dU)),
        np.zeros((Tn, dX)),
        np.broadcast_to(1e-4 * np.eye(dX), (Tn, dX, dX)),
        np.ones(dX),
        1e-2 * np.eye(dX),
    )
    cost = QuadraticCost(
        np.zeros((Tn, dX + dU, dX + dU)), rng.standard_normal((Tn, dX + dU)), np.zeros(Tn)
    )
    reference = LinearGaussianPolicy(
        np.broadcast_to(Kr, (Tn, dU, dX)),
        np.zeros((Tn, dU)),
        np.broadcast_to(1e-6 * np.eye(dU), (Tn, dU, dU)),
    )
    PKLm, PKLv = kl_penalty(reference)
    with pytest.raises(NotPositiveDefiniteError):
        textbook_backward(dyn.Fm, dyn.fv, cost.Cm / 1e8 + PKLm, cost.cv / 1e8 + PKLv)
    sol = solve_kl_constrained(dyn, cost, reference, 1.0)
    assert sol.status == "converged" and abs(sol.kl - 1.0) <= 0.1
    assert np.all(np.linalg.eigvalsh(sol.policy.cov) > 0)


def test_search_out_of_passes_returns_a_feasible_solution_with_a_warning() -> None:
    rng = np.random.default_rng(9)
    dyn = random_dynamics(rng, T, DX, DU, 1.0)
    cost = random_cost(rng, T, DX, DU)
    reference = random_policy(rng)
    for eta0 in (1e-8, 1.0, 1e8):  # bracketing up, narrowing, bracketing down
        with pytest.warns(RuntimeWarning, match="after 3 passes"):
            sol = solve_kl_constrained(
                dyn, cost, reference, 1.0, eta0=eta0, kl_tol=1e-9, max_passes=3
            )
        assert sol.status == "max_passes" and sol.n_passes == 3
        assert 0.0 <= sol.kl <= 1.0
        assert sol.kl == pytest.approx(
            policy_kl(sol.policy, reference, *forward_pass(dyn, sol.policy)).sum(), abs=1e-12
        )


def test_discount_spreads_the_update_over_the_horizon_of_an_unstable_closed_loop() -> None:
    """Linear cost (SUPERball's), reference closed loop with spectral radius 1.3: the update
    only shifts the offsets k_t (the gains stay the reference's), by the cost-to-go gradient,
    which grows backwards through the loop, so undiscounted the first fifth of the horizon
    takes nearly all of the KL budget; with γ = 1/1.3 the later steps get their share."""
    rng = np.random.default_rng(12)
    Tn = 40
    dyn, cost, reference = unstable_loop_linear_cost(rng, Tn, 5, 2, 1.3)
    radius = np.max(np.abs(np.linalg.eigvals(dyn.Fx[0] + dyn.Fu[0] @ reference.K[0])))
    assert radius == pytest.approx(1.3)
    share = {}
    for gamma in (1.0, 1.0 / radius):
        sol = solve_kl_constrained(dyn, cost, reference, 5.0, discount=gamma)
        assert sol.status == "converged"
        np.testing.assert_allclose(sol.policy.K, reference.K, atol=1e-8)
        dk2 = np.sum((sol.policy.k - reference.k) ** 2, axis=1)
        share[gamma] = dk2[: Tn // 5].sum() / dk2.sum()
    assert share[1.0] > 0.9
    assert share[1.0 / radius] < 0.5
