"""LinearGaussianPolicy, LinearDynamics and QuadraticCost: sampling, expansions, errors."""

from __future__ import annotations

import numpy as np
import pytest
from local_systems import random_cost, random_spd

from sb3_mdgps.local import LinearDynamics, LinearGaussianPolicy, QuadraticCost, geometric_mean


def make_policy(rng: np.random.Generator, T: int = 4, dX: int = 3, dU: int = 2):
    cov = np.stack([random_spd(rng, dU) for _ in range(T)])
    return LinearGaussianPolicy(rng.standard_normal((T, dU, dX)), rng.standard_normal((T, dU)), cov)


def test_act_samples_have_policy_moments() -> None:
    rng = np.random.default_rng(0)
    pol = make_policy(rng)
    x = rng.standard_normal(3)
    u = pol.act(2, np.broadcast_to(x, (50_000, 3)), rng=rng)
    assert np.allclose(u.mean(axis=0), pol.K[2] @ x + pol.k[2], atol=0.02)
    assert np.allclose(np.cov(u.T), pol.cov[2], atol=0.03)
    assert np.allclose(pol.act(2, x, noise=np.zeros(2)), pol.mean(2, x))


def _log_density(pol: LinearGaussianPolicy, t: int, x: np.ndarray, u: np.ndarray) -> float:
    r = u - pol.mean(t, x)
    return float(-0.5 * r @ pol.precision[t] @ r - 0.5 * pol.log_det_cov[t])


def test_geometric_mean_is_the_normalised_product_of_the_powers() -> None:
    """log g(u|x) = w log p(u|x) + (1-w) log q(u|x) - log Z(x): differences in u at one x
    agree, whatever the state."""
    rng = np.random.default_rng(3)
    p, q = make_policy(rng), make_policy(rng)
    g = geometric_mean(p, q, 0.3)
    for t in range(p.T):
        x = rng.standard_normal(3)
        u1, u2 = rng.standard_normal(2), rng.standard_normal(2)
        want = (0.3 * (_log_density(p, t, x, u1) - _log_density(p, t, x, u2))
                + 0.7 * (_log_density(q, t, x, u1) - _log_density(q, t, x, u2)))
        assert _log_density(g, t, x, u1) - _log_density(g, t, x, u2) == pytest.approx(want)
    assert geometric_mean(p, q, 1.0) is p and geometric_mean(p, q, 0.0) is q
    with pytest.raises(ValueError, match="weight must be in"):
        geometric_mean(p, q, 1.2)
    with pytest.raises(ValueError, match="differ in shape"):
        geometric_mean(p, make_policy(rng, T=3), 0.5)


def test_mean_actions_of_trajectories_are_each_steps_mean() -> None:
    rng = np.random.default_rng(5)
    pol = make_policy(rng)
    X = rng.standard_normal((7, pol.T, 3))
    U = pol.mean_actions(X)
    assert U.shape == (7, pol.T, 2)
    for t in range(pol.T):
        np.testing.assert_allclose(U[:, t], pol.mean(t, X[:, t]), atol=1e-12)
    with pytest.raises(ValueError, match="X must have shape"):
        pol.mean_actions(X[:, :-1])


def test_cholesky_and_precision_are_consistent() -> None:
    pol = make_policy(np.random.default_rng(1))
    assert np.allclose(pol.chol @ np.swapaxes(pol.chol, 1, 2), pol.cov)
    assert np.allclose(pol.precision @ pol.cov, np.eye(2), atol=1e-10)
    assert np.allclose(pol.log_det_cov, np.linalg.slogdet(pol.cov)[1])


def test_policy_arrays_are_read_only() -> None:
    pol = make_policy(np.random.default_rng(2))
    with pytest.raises(ValueError):
        pol.cov[0, 0, 0] = -1.0


def test_policy_rejects_bad_input() -> None:
    T, dX, dU = 3, 2, 2
    K, k = np.zeros((T, dU, dX)), np.zeros((T, dU))
    cov = np.broadcast_to(np.eye(dU), (T, dU, dU)).copy()
    cov[1] = np.diag([1.0, -1.0])
    with pytest.raises(ValueError, match=r"cov\[1\] is not positive definite"):
        LinearGaussianPolicy(K, k, cov)
    with pytest.raises(ValueError, match="k must have shape"):
        LinearGaussianPolicy(K, np.zeros((T, dU + 1)), np.eye(dU)[None].repeat(T, 0))
    with pytest.raises(ValueError, match="K has non-finite"):
        LinearGaussianPolicy(np.full((T, dU, dX), np.nan), k, np.eye(dU)[None].repeat(T, 0))
    with pytest.raises(ValueError, match="variance must be > 0, got -1"):
        LinearGaussianPolicy.constant(T, dX, dU, variance=-1.0)
    with pytest.raises(IndexError, match="t=3"):
        LinearGaussianPolicy.constant(T, dX, dU).act(3, np.zeros(dX))


def test_dynamics_rejects_bad_input() -> None:
    T, dX, dU = 2, 3, 1
    Fm, fv = np.zeros((T, dX, dX + dU)), np.zeros((T, dX))
    cov, x0, x0_cov = np.zeros((T, dX, dX)), np.zeros(dX), np.eye(dX)
    bad = cov.copy()
    bad[1] = -np.eye(dX)
    with pytest.raises(ValueError, match=r"cov\[1\] is not positive semi-definite"):
        LinearDynamics(Fm, fv, bad, x0, x0_cov)
    with pytest.raises(ValueError, match="x0_mean must have shape"):
        LinearDynamics(Fm, fv, cov, np.zeros(dX + 1), x0_cov)
    with pytest.raises(ValueError, match="dU >= 1"):
        LinearDynamics(np.zeros((T, dX, dX)), fv, cov, x0, x0_cov)


def quadratic_derivatives(C, c, c0, X, U):
    """Exact derivatives of the quadratic ½ yᵀ C y + cᵀ y + c0 along samples (N, T, .)."""
    dX = X.shape[-1]
    y = np.concatenate([X, U], axis=-1)
    l = 0.5 * np.einsum("nti,ij,ntj->nt", y, C, y) + y @ c + c0
    g = y @ C + c
    shape = X.shape[:2]
    return (
        l,
        g[..., :dX],
        g[..., dX:],
        np.broadcast_to(C[:dX, :dX], (*shape, dX, dX)),
        np.broadcast_to(C[dX:, dX:], (*shape, *C[dX:, dX:].shape)),
        np.broadcast_to(C[dX:, :dX], (*shape, *C[dX:, :dX].shape)),
    )


def test_from_derivatives_recovers_a_quadratic_exactly() -> None:
    """Expanding a quadratic anywhere gives back its coefficients, whatever the samples."""
    rng = np.random.default_rng(3)
    N, T, dX, dU = 5, 4, 3, 2
    C = random_spd(rng, dX + dU) - 0.5 * np.eye(dX + dU)  # indefinite is fine
    c, c0 = rng.standard_normal(dX + dU), 1.7
    X, U = rng.standard_normal((N, T + 1, dX)), rng.standard_normal((N, T, dU))
    cost = QuadraticCost.from_derivatives(X, U, *quadratic_derivatives(C, c, c0, X[:, :T], U))
    assert np.allclose(cost.Cm, C)
    assert np.allclose(cost.cv, c)
    assert np.allclose(cost.cc, c0)


def test_from_samples_is_a_taylor_expansion_at_each_sample() -> None:
    """For a non-quadratic cost and one sample, the model matches value and gradient there."""
    rng = np.random.default_rng(4)
    T, dX, dU = 3, 2, 2

    def cost_fn(X: np.ndarray, U: np.ndarray):
        l = np.sin(X).sum(-1) + 0.5 * (U**2).sum(-1) + X[:, 0] * U[:, 1]
        lx = np.cos(X)
        lx[:, 0] += U[:, 1]
        lu = U.copy()
        lu[:, 1] += X[:, 0]
        lxx = np.stack([np.diag(-np.sin(x)) for x in X])
        luu = np.broadcast_to(np.eye(dU), (T, dU, dU))
        lux = np.zeros((T, dU, dX))
        lux[:, 1, 0] = 1.0
        return l, lx, lu, lxx, luu, lux

    X, U = rng.standard_normal((1, T + 1, dX)), rng.standard_normal((1, T, dU))
    model = QuadraticCost.from_samples(X, U, cost_fn)
    l, lx, lu, *_ = cost_fn(X[0, :T], U[0])
    assert np.allclose(model.evaluate(X[0, :T], U[0]), l)
    y = np.concatenate([X[0, :T], U[0]], axis=-1)
    grad = np.einsum("tij,tj->ti", model.Cm, y) + model.cv
    assert np.allclose(grad, np.hstack([lx, lu]))


def test_expected_cost_matches_monte_carlo() -> None:
    rng = np.random.default_rng(5)
    T, dX, dU = 3, 2, 1
    cost = random_cost(rng, T, dX, dU)
    mu = rng.standard_normal((T, dX + dU))
    sigma = np.stack([random_spd(rng, dX + dU) for _ in range(T)])
    ys = np.stack([rng.multivariate_normal(mu[t], sigma[t], 200_000) for t in range(T)], axis=1)
    mc = cost.evaluate(ys[..., :dX], ys[..., dX:]).mean(axis=0)
    assert np.allclose(cost.expected(mu, sigma), mc, rtol=0.02, atol=0.02)


def test_cost_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="cv must have shape"):
        QuadraticCost(np.zeros((2, 3, 3)), np.zeros((2, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="lux must have shape"):
        QuadraticCost.from_derivatives(
            np.zeros((1, 2, 2)),
            np.zeros((1, 2, 1)),
            np.zeros((1, 2)),
            np.zeros((1, 2, 2)),
            np.zeros((1, 2, 1)),
            np.zeros((1, 2, 2, 2)),
            np.zeros((1, 2, 1, 1)),
            np.zeros((1, 2, 2, 1)),
        )


def test_hot_paths_run_with_one_blas_thread_and_restore_the_setting() -> None:
    from threadpoolctl import threadpool_info, threadpool_limits

    from sb3_mdgps.local._linalg import single_threaded_blas

    def blas_threads() -> set[int]:
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    inside = single_threaded_blas(blas_threads)
    with threadpool_limits(limits=2, user_api="blas"):
        assert inside() == {1}
        assert blas_threads() == {2}
