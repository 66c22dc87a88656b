"""fit_dynamics and GMMPrior (issue 3, fourth proof)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from local_systems import random_matrix_with_radius, random_spd

from sb3_mdgps.local import GMMPrior, fit_dynamics, transition_tuples


class LinearSystem:
    """x_{t+1} = A_t x_t + B_t u_t + c_t + w_t, w_t ~ N(0, W_t), with optional bounded
    nonlinearity ``bend`` · tanh(2 C x_t) (zero for an exactly linear-Gaussian system).
    A time-invariant system (physics is) is what a prior pooled over time steps can learn."""

    def __init__(self, rng, T, dX, dU, noise=0.05, bend=0.0, time_varying=True):
        self.rng, self.T, self.dX, self.dU = rng, T, dX, dU
        n = T if time_varying else 1
        self.A = np.stack([random_matrix_with_radius(rng, dX, 0.95) for _ in range(n)])
        self.B = 0.5 * rng.standard_normal((n, dX, dU))
        self.c = 0.1 * rng.standard_normal((n, dX))
        self.W = np.stack([noise**2 * random_spd(rng, dX) for _ in range(n)])
        if not time_varying:
            self.A, self.B, self.c, self.W = (
                np.repeat(a, T, axis=0) for a in (self.A, self.B, self.c, self.W)
            )
        self.C = rng.standard_normal((dX, dX)) / np.sqrt(dX)
        self.bend = bend

    def sample(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        X = np.empty((n, self.T + 1, self.dX))
        U = self.rng.standard_normal((n, self.T, self.dU))
        X[:, 0] = 0.5 * self.rng.standard_normal((n, self.dX))
        for t in range(self.T):
            w = self.rng.multivariate_normal(np.zeros(self.dX), self.W[t], size=n)
            X[:, t + 1] = (
                X[:, t] @ self.A[t].T
                + U[:, t] @ self.B[t].T
                + self.c[t]
                + self.bend * np.tanh(2 * X[:, t] @ self.C.T)
                + w
            )
        return X, U


def test_fit_recovers_known_system_with_shrinking_error() -> None:
    rng = np.random.default_rng(0)
    sys = LinearSystem(rng, T=4, dX=3, dU=2)
    Fm_true = np.concatenate([sys.A, sys.B], axis=2)
    errors = []
    for n in (30, 300, 3000):
        dyn = fit_dynamics(*sys.sample(n))
        errors.append(
            (
                np.abs(dyn.Fm - Fm_true).max(),
                np.abs(dyn.fv - sys.c).max(),
                np.abs(dyn.cov - sys.W).max() / np.abs(sys.W).max(),
            )
        )
    errors = np.array(errors)
    assert np.all(np.diff(errors, axis=0) < 0), errors
    assert np.all(errors[-1] < [0.02, 0.01, 0.1]), errors[-1]


def test_fit_rejects_bad_input() -> None:
    X, U = np.zeros((1, 3, 2)), np.zeros((1, 2, 1))
    with pytest.raises(ValueError, match="needs N >= 2 samples without a prior, got N=1"):
        fit_dynamics(X, U)
    with pytest.raises(ValueError, match=r"X must have shape \(N=2, T\+1=3, dX\)"):
        fit_dynamics(np.zeros((2, 2, 2)), np.zeros((2, 2, 1)))


@pytest.mark.parametrize("r", [0.0, 0.5, 3.0])
def test_relative_ridge_shrinks_orthogonal_gains_by_one_plus_r(r: float) -> None:
    # Zero-mean, mutually orthogonal x and u with equal variances: the ridge scales each
    # variance by 1 + r, so the least-squares gains of x' = 2 x + 3 u shrink exactly by it.
    x0 = np.array([1.0, -1.0, 1.0, -1.0])
    u = np.array([1.0, 1.0, -1.0, -1.0])
    X = np.stack([x0, 2.0 * x0 + 3.0 * u], axis=1)[:, :, None]  # (4, 2, 1)
    dyn = fit_dynamics(X, u[:, None, None], regularization=0.0, relative_regularization=r)
    np.testing.assert_allclose(dyn.Fm[0], [[2.0 / (1.0 + r), 3.0 / (1.0 + r)]], atol=1e-12)
    # The variance the shrunk gains no longer explain is moved to the noise, not lost.
    explained = (2.0**2 + 3.0**2) * (1.0 - 1.0 / (1.0 + r))
    np.testing.assert_allclose(dyn.cov[0, 0, 0], explained + 1e-6, atol=1e-12)


def test_negative_relative_ridge_is_named() -> None:
    X, U = np.zeros((2, 3, 2)), np.zeros((2, 2, 1))
    with pytest.raises(ValueError, match="relative_regularization.*-0.1"):
        fit_dynamics(X, U, relative_regularization=-0.1)


def held_out_error(dyn, X, U) -> float:
    """Mean squared one-step prediction error on held-out transitions."""
    pred = np.stack([dyn.predict(t, X[:, t], U[:, t]) for t in range(U.shape[1])], axis=1)
    return float(((X[:, 1:] - pred) ** 2).mean())


@pytest.mark.parametrize("projection_dim", [None, 16])
def test_prior_makes_five_sample_fit_in_108_dims_well_posed(projection_dim) -> None:
    rng = np.random.default_rng(1)
    sys = LinearSystem(rng, T=5, dX=96, dU=12, noise=0.02, bend=0.3, time_varying=False)
    prior = GMMPrior(
        max_clusters=40,
        min_samples_per_cluster=40,
        max_samples=20,
        projection_dim=projection_dim,
    )
    for _ in range(2):  # two earlier iterations of 10 samples
        prior.update(*sys.sample(10))
    assert prior.n_trajectories == 20 and prior.n_components == 2  # 100 tuples // 40

    X, U = sys.sample(5)
    prior.update(X, U)
    assert prior.n_trajectories == 20  # the oldest 5 were dropped
    with_prior = fit_dynamics(X, U, prior)
    without = fit_dynamics(X, U)
    for dyn in (with_prior, without):
        assert np.all(np.isfinite(dyn.Fm)) and np.all(np.isfinite(dyn.fv))
        assert np.all(np.linalg.eigvalsh(dyn.cov) > 0)
        assert np.all(np.linalg.eigvalsh(dyn.x0_cov) > 0)
    Xh, Uh = sys.sample(40)
    err_prior, err_plain = held_out_error(with_prior, Xh, Uh), held_out_error(without, Xh, Uh)
    assert err_prior < 0.1 * err_plain, (err_prior, err_plain)


@pytest.mark.parametrize("projection_dim", [None, 3])
def test_single_component_prior_is_the_data_moments(projection_dim) -> None:
    """With one component the prior is the Gaussian of all kept tuples (+ reg_covar)."""
    rng = np.random.default_rng(2)
    X, U = rng.standard_normal((6, 4, 3)), rng.standard_normal((6, 3, 2))
    prior = GMMPrior(min_samples_per_cluster=1000, strength=2.0, projection_dim=projection_dim)
    prior.update(X, U)
    Z = transition_tuples(X, U).reshape(-1, 8)
    niw = prior.eval(transition_tuples(X, U).swapaxes(0, 1))
    assert niw.mu0.shape == (3, 8) and niw.Phi.shape == (3, 8, 8)
    cov = np.cov(Z.T, bias=True) + 1e-6 * np.eye(8)
    assert np.allclose(niw.mu0, Z.mean(axis=0), atol=1e-10)
    assert np.allclose(niw.Phi, 2.0 * cov, atol=1e-8)
    assert np.allclose(niw.m, 2.0) and np.allclose(niw.n0, 2.0)


def test_pickled_prior_is_the_same_prior_without_its_derived_moments() -> None:
    """A checkpoint holds the prior; its flattened second moments (as large as the
    covariances) are recomputed on loading, bit for bit, rather than stored."""
    rng = np.random.default_rng(4)
    sys = LinearSystem(rng, T=5, dX=20, dU=4, noise=0.02, bend=0.3, time_varying=False)
    prior = GMMPrior(min_samples_per_cluster=10, projection_dim=6)
    prior.update(*sys.sample(20))
    blob = pickle.dumps(prior)
    restored = pickle.loads(blob)
    np.testing.assert_array_equal(restored._second, prior._second)
    points = transition_tuples(*sys.sample(3)).swapaxes(0, 1)
    a, b = prior.eval(points), restored.eval(points)
    for field in ("mu0", "Phi", "m", "n0"):  # (BLAS may round unpickled arrays differently)
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-12, atol=0)
    kept = sum(z.nbytes for z in prior._trajectories)
    assert len(blob) < kept + 1.5 * prior._covs.nbytes  # no second copy of the moments


def test_strong_prior_dominates_the_fit() -> None:
    """With a huge pseudo-count the fit is the prior's own conditional Gaussian."""
    rng = np.random.default_rng(3)
    sys = LinearSystem(rng, T=3, dX=2, dU=1, noise=0.05, time_varying=False)
    X, U = sys.sample(2000)
    prior = GMMPrior(min_samples_per_cluster=10**6, max_samples=2000, strength=1e9)
    prior.update(X, U)
    # Two fresh samples alone say little; the prior (all 2000) decides.
    Xn, Un = sys.sample(2)
    strong = fit_dynamics(Xn, Un, prior)
    strong_err = np.abs(strong.Fm[:, :, :2] - sys.A).max()
    plain_err = np.abs(fit_dynamics(Xn, Un).Fm[:, :, :2] - sys.A).max()
    assert strong_err < 0.02 and plain_err > 5 * strong_err, (strong_err, plain_err)


def test_gmm_prior_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="max_clusters must be a positive integer, got 0"):
        GMMPrior(max_clusters=0)
    with pytest.raises(ValueError, match="strength must be > 0, got -1"):
        GMMPrior(strength=-1.0)
    prior = GMMPrior()
    with pytest.raises(RuntimeError, match="before any update"):
        prior.eval(np.zeros((1, 5, 8)))
    prior.update(np.zeros((3, 4, 3)) + np.arange(3.0)[:, None, None], np.zeros((3, 3, 2)))
    with pytest.raises(ValueError, match="tuples have dimension 9, earlier updates had 8"):
        prior.update(np.zeros((3, 4, 3)), np.zeros((3, 3, 3)))
