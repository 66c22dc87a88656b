"""LQR and forward pass against independent solutions (issue 3, first proof)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from local_systems import random_cost, random_dynamics

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    NotPositiveDefiniteError,
    QuadraticCost,
    backward_pass,
    forward_pass,
    lqr,
)


def riccati_affine(dynamics: LinearDynamics, cost: QuadraticCost):
    """Textbook discrete Riccati recursion on the augmented state z = [x; 1], which turns the
    affine dynamics and linear cost terms into a homogeneous LQ problem with cross terms."""
    T, dX, dU = dynamics.T, dynamics.dX, dynamics.dU
    n = dX + 1
    P = np.zeros((n, n))
    K = np.empty((T, dU, dX))
    k = np.empty((T, dU))
    S_inv = np.empty((T, dU, dU))
    for t in reversed(range(T)):
        A = np.zeros((n, n))
        A[:dX, :dX] = dynamics.Fx[t]
        A[:dX, dX] = dynamics.fv[t]
        A[dX, dX] = 1.0
        B = np.vstack([dynamics.Fu[t], np.zeros((1, dU))])
        C, c = cost.Cm[t], cost.cv[t]
        Q = np.zeros((n, n))
        Q[:dX, :dX] = C[:dX, :dX]
        Q[:dX, dX] = Q[dX, :dX] = c[:dX]
        Q[dX, dX] = 2 * cost.cc[t]
        R = C[dX:, dX:]
        N = np.vstack([C[:dX, dX:], c[dX:][None]])
        S = R + B.T @ P @ B
        L = B.T @ P @ A + N.T
        gain = -np.linalg.solve(S, L)
        P = Q + A.T @ P @ A + L.T @ gain
        P = 0.5 * (P + P.T)
        K[t], k[t], S_inv[t] = gain[:, :dX], gain[:, dX], np.linalg.inv(S)
    return K, k, S_inv


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("radius", [0.8, 1.3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lqr_matches_riccati(radius: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    T, dX, dU = 25, 6, 3
    dyn = random_dynamics(rng, T, dX, dU, radius)
    cost = random_cost(rng, T, dX, dU)
    pol = lqr(dyn, cost)
    K, k, cov = riccati_affine(dyn, cost)
    assert rel_err(pol.K, K) < 1e-8
    assert rel_err(pol.k, k) < 1e-8
    assert rel_err(pol.cov, cov) < 1e-8


@pytest.mark.parametrize("gamma", [0.9, 0.5])
def test_discounted_backward_pass_solves_the_discounted_problem(gamma: float) -> None:
    """Discounting the next step's value by γ is minimising Σ γ^t c_t: the same mean
    controller as the undiscounted pass on the costs γ^t c_t (against the Riccati solution of
    that problem), with covariance (γ^t Quu)⁻¹ scaled back by γ^t; γ = 1 is plain LQR."""
    rng = np.random.default_rng(7)
    T, dX, dU = 20, 5, 2
    dyn = random_dynamics(rng, T, dX, dU, 1.2)
    cost = random_cost(rng, T, dX, dU)
    w = gamma ** np.arange(T)
    weighted = QuadraticCost(cost.Cm * w[:, None, None], cost.cv * w[:, None], cost.cc * w)
    K, k, cov = backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, discount=gamma)
    K_ref, k_ref, cov_ref = riccati_affine(dyn, weighted)
    assert rel_err(K, K_ref) < 1e-8
    assert rel_err(k, k_ref) < 1e-8
    assert rel_err(cov, cov_ref * w[:, None, None]) < 1e-8
    plain = lqr(dyn, cost)
    K1, k1, _ = backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, discount=1.0)
    assert np.array_equal(K1, plain.K) and np.array_equal(k1, plain.k)
    assert rel_err(K, plain.K) > 1e-3  # the discount does change the answer
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="discount must be in"):
            backward_pass(dyn.Fm, dyn.fv, cost.Cm, cost.cv, discount=bad)


def test_long_horizon_gain_converges_to_dare() -> None:
    """On a time-invariant unstable system the first gain of a long horizon equals the
    infinite-horizon gain from scipy's discrete algebraic Riccati solver."""
    rng = np.random.default_rng(3)
    dX, dU, T = 4, 2, 300
    A = np.eye(dX) + 0.1 * rng.standard_normal((dX, dX))
    A *= 1.2 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((dX, dU))
    Q, R = np.diag([1.0, 2.0, 0.5, 1.0]), np.diag([0.3, 0.7])
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K_inf = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    Cm = np.broadcast_to(scipy.linalg.block_diag(Q, R), (T, dX + dU, dX + dU))
    dyn = LinearDynamics(
        np.broadcast_to(np.hstack([A, B]), (T, dX, dX + dU)),
        np.zeros((T, dX)),
        np.zeros((T, dX, dX)),
        np.zeros(dX),
        np.zeros((dX, dX)),
    )
    pol = lqr(dyn, QuadraticCost(Cm, np.zeros((T, dX + dU)), np.zeros(T)))
    assert rel_err(pol.K[0], K_inf) < 1e-8
    assert np.allclose(pol.k, 0.0)


def test_lqr_raises_on_non_pd_quu() -> None:
    rng = np.random.default_rng(4)
    T, dX, dU = 5, 3, 2
    dyn = random_dynamics(rng, T, dX, dU, 0.9)
    Cm = np.zeros((T, dX + dU, dX + dU))  # linear cost: no curvature in u at all
    with pytest.raises(NotPositiveDefiniteError, match="time step 4"):
        lqr(dyn, QuadraticCost(Cm, np.ones((T, dX + dU)), np.zeros(T)))


def test_lqr_rejects_mismatched_horizon() -> None:
    rng = np.random.default_rng(5)
    with pytest.raises(ValueError, match="T, dX\\+dU"):
        lqr(random_dynamics(rng, 5, 3, 2, 0.9), random_cost(rng, 4, 3, 2))


def test_forward_pass_matches_monte_carlo() -> None:
    rng = np.random.default_rng(6)
    T, dX, dU, N = 8, 3, 2, 40_000
    dyn = random_dynamics(rng, T, dX, dU, 1.1, noise=0.05)
    pol = LinearGaussianPolicy(
        0.3 * rng.standard_normal((T, dU, dX)),
        rng.standard_normal((T, dU)),
        np.broadcast_to(0.2 * np.eye(dU), (T, dU, dU)),
    )
    mu, sigma = forward_pass(dyn, pol)

    x = rng.multivariate_normal(dyn.x0_mean, dyn.x0_cov, size=N)
    ys = np.empty((T, N, dX + dU))
    for t in range(T):
        u = pol.act(t, x, rng=rng)
        ys[t] = np.hstack([x, u])
        w = rng.multivariate_normal(np.zeros(dX), dyn.cov[t], size=N)
        x = dyn.predict(t, x, u) + w
    emp_mu = ys.mean(axis=1)
    emp_sigma = np.einsum("tni,tnj->tij", ys - emp_mu[:, None], ys - emp_mu[:, None]) / N
    scale = np.sqrt(np.diagonal(sigma, axis1=1, axis2=2))
    # Standard error of a mean is sd/sqrt(N) ~ 0.005 sd; of a covariance ~ 0.007 var.
    assert np.all(np.abs(emp_mu - mu) < 0.03 * scale)
    assert np.all(np.abs(emp_sigma - sigma) < 0.04 * scale[:, :, None] * scale[:, None, :])


def test_lqr_mean_beats_perturbed_gains() -> None:
    """The LQR controller's expected cost is a minimum: perturbing its gains raises it."""
    rng = np.random.default_rng(7)
    T, dX, dU = 15, 4, 2
    dyn = random_dynamics(rng, T, dX, dU, 1.1)
    cost = random_cost(rng, T, dX, dU)
    pol = lqr(dyn, cost)
    # Compare at a fixed covariance so only the mean controller differs.
    base = LinearGaussianPolicy(pol.K, pol.k, np.broadcast_to(0.1 * np.eye(dU), pol.cov.shape))
    best = cost.expected(*forward_pass(dyn, base)).sum()
    for _ in range(10):
        other = LinearGaussianPolicy(
            base.K + 0.01 * rng.standard_normal(base.K.shape),
            base.k + 0.01 * rng.standard_normal(base.k.shape),
            base.cov,
        )
        assert cost.expected(*forward_pass(dyn, other)).sum() > best
