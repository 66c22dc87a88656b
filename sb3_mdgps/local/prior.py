"""Gaussian-mixture prior for dynamics fitting (Levine & Abbeel 2014, Section 3.3; the paper's
runs used 40 clusters, at least 40 tuples per cluster, the last 20 trajectories).

A mixture fitted to [x_t; u_t; x_{t+1}] tuples from recent iterations captures the dynamics
of the regions the robot visits; at a given time step the responsibilities of the current
tuples select the relevant clusters, whose moment-matched Gaussian becomes a
normal-inverse-Wishart prior that makes a fit from a handful of samples well posed.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from sklearn.mixture import GaussianMixture

from sb3_mdgps.local._linalg import single_threaded_blas, symmetrize
from sb3_mdgps.local.fit import NIWPrior, transition_tuples


class GMMPrior:
    """Dynamics prior from a Gaussian mixture over recent transition tuples.

    Args:
        max_clusters: upper bound on the number of mixture components.
        min_samples_per_cluster: components = min(max_clusters, tuples // this), at least 1.
        max_samples: number of most recent trajectories kept.
        strength: pseudo-count m = n₀ of the prior (1: worth one sample).
        projection_dim: None fits the mixture in the full tuple space, as the reference
            does. An integer r clusters on the r leading principal components of the
            standardised tuples instead and then computes each component's mean and
            covariance in the full space from its responsibilities. EM costs K·n·D² per
            iteration, so at SUPERball sizes (D = 2·96 + 12 = 204) r = 16 cuts the CPU time
            of a round of updates about 4x, for one-step prediction errors about 17 %
            above the full-space mixture's and two orders of magnitude below no prior
            (benchmarks/bench_local.py, on a synthetic system).
        max_iter, tol: EM limits (scikit-learn's convergence test on the change of the mean
            log-likelihood per tuple, which also works when it is negative). The clusters
            only select which data inform the prior: at SUPERball sizes, fits predicted
            equally well with tol 1e-1, 1e-2 or 1e-3, and 1e-2 halves the EM time of 1e-3.
        reg_covar: added to the diagonal of every component covariance.
        random_state: seed of the k-means initialisation.
    """

    def __init__(
        self,
        max_clusters: int = 50,
        min_samples_per_cluster: int = 20,
        max_samples: int = 20,
        strength: float = 1.0,
        *,
        projection_dim: int | None = None,
        max_iter: int = 100,
        tol: float = 1e-2,
        reg_covar: float = 1e-6,
        random_state: int | None = 0,
    ) -> None:
        for name, value in (
            ("max_clusters", max_clusters),
            ("min_samples_per_cluster", min_samples_per_cluster),
            ("max_samples", max_samples),
            ("max_iter", max_iter),
            ("projection_dim", 1 if projection_dim is None else projection_dim),
        ):
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value}")
        if not strength > 0:
            raise ValueError(f"strength must be > 0, got {strength}")
        if not reg_covar >= 0:
            raise ValueError(f"reg_covar must be >= 0, got {reg_covar}")
        self.max_clusters = int(max_clusters)
        self.min_samples_per_cluster = int(min_samples_per_cluster)
        self.strength = float(strength)
        self.projection_dim = None if projection_dim is None else int(projection_dim)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.reg_covar = float(reg_covar)
        self.random_state = random_state
        self._trajectories: deque[np.ndarray] = deque(maxlen=int(max_samples))
        self._gmm: GaussianMixture | None = None
        self._dim: int | None = None
        # Feature map z -> ((z - center) / scale) @ components.T, None for the full space.
        self._center: np.ndarray | None = None
        self._scale: np.ndarray | None = None
        self._components: np.ndarray | None = None
        # Full-space component moments (K, D), (K, D, D), and second moments about the data
        # mean ``_origin``, flattened (K, D*D), so eval is one matrix product.
        self._means: np.ndarray | None = None
        self._covs: np.ndarray | None = None
        self._origin: np.ndarray | None = None
        self._second: np.ndarray | None = None

    @property
    def n_trajectories(self) -> int:
        """Number of trajectories currently kept."""
        return len(self._trajectories)

    @property
    def n_components(self) -> int:
        """Number of mixture components (0 before the first update)."""
        return 0 if self._gmm is None else self._gmm.n_components

    @property
    def gmm(self) -> GaussianMixture | None:
        """The fitted mixture (None before the first update); in feature space when
        ``projection_dim`` is set."""
        return self._gmm

    @property
    def means(self) -> np.ndarray | None:
        """Full-space component means (K, D)."""
        return self._means

    @property
    def covariances(self) -> np.ndarray | None:
        """Full-space component covariances (K, D, D)."""
        return self._covs

    @single_threaded_blas
    def update(self, X: np.ndarray, U: np.ndarray) -> None:
        """Add trajectories X (N, T+1, dX), U (N, T, dU), drop the oldest beyond
        ``max_samples`` and refit the mixture (warm-started in the full space when the
        component count is unchanged)."""
        Z = transition_tuples(X, U)
        if self._dim is not None and Z.shape[2] != self._dim:
            raise ValueError(f"tuples have dimension {Z.shape[2]}, earlier updates had {self._dim}")
        self._dim = D = Z.shape[2]
        self._trajectories.extend(Z)
        data = np.concatenate(list(self._trajectories), axis=0)
        n = data.shape[0]
        if n < 2:
            raise ValueError(f"GMMPrior needs at least 2 tuples, got {n}")
        K = max(1, min(self.max_clusters, n // self.min_samples_per_cluster))
        full_space = self.projection_dim is None or self.projection_dim >= min(D, n)
        if full_space:
            features = data
            if self._gmm is not None and self._gmm.n_components == K and self._center is None:
                gmm = self._gmm
            else:
                gmm = self._new_gmm(K, warm_start=True)
        else:
            features = self._fit_projection(data)
            gmm = self._new_gmm(K, warm_start=False)  # a new basis invalidates old means
        gmm.fit(features)
        self._gmm = gmm
        if full_space:
            self._center = self._scale = self._components = None
            means, covs = gmm.means_, symmetrize(gmm.covariances_)
        else:
            means, covs = self._full_moments(data, gmm.predict_proba(features))
        self._means, self._covs = means, covs
        self._origin = data.mean(axis=0)
        self._second = self._second_moments()

    def _second_moments(self) -> np.ndarray:
        dev = self._means - self._origin
        K, D = self._means.shape
        return (self._covs + dev[:, :, None] * dev[:, None, :]).reshape(K, D * D)

    def __getstate__(self) -> dict:
        # the second moments are a function of the stored moments: recomputed on unpickling
        # (bit for bit, the same operations) instead of doubling a checkpoint's size
        state = self.__dict__.copy()
        state["_second"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self._means is not None:
            self._second = self._second_moments()

    def _new_gmm(self, K: int, warm_start: bool) -> GaussianMixture:
        return GaussianMixture(
            n_components=K,
            covariance_type="full",
            tol=self.tol,
            reg_covar=self.reg_covar,
            max_iter=self.max_iter,
            random_state=self.random_state,
            # k-means++ seeding without Lloyd iterations: EM refines it anyway.
            init_params="k-means++",
            warm_start=warm_start,
        )

    def _fit_projection(self, data: np.ndarray) -> np.ndarray:
        """Principal components of the standardised tuples; returns the features of data."""
        self._center = data.mean(axis=0)
        # Floor the scale so dimensions that never vary are not blown up.
        self._scale = np.maximum(data.std(axis=0), 1e-3)
        standard = (data - self._center) / self._scale
        # Leading eigenvectors of the D x D scatter matrix (cheaper than an SVD of the data).
        _, vecs = np.linalg.eigh(standard.T @ standard)
        self._components = vecs[:, ::-1][:, : self.projection_dim].T
        return standard @ self._components.T

    def _features(self, points: np.ndarray) -> np.ndarray:
        if self._components is None:
            return points
        return ((points - self._center) / self._scale) @ self._components.T

    def _full_moments(self, data: np.ndarray, resp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Responsibility-weighted mean and covariance of each component in the full space.

        Tuples with negligible responsibility are skipped: in high dimension the
        responsibilities are nearly hard, so the cost is about n·D² rather than K·n·D².
        """
        K, D = resp.shape[1], data.shape[1]
        nk = resp.sum(axis=0)
        means = np.empty((K, D))
        covs = np.empty((K, D, D))
        eye = self.reg_covar * np.eye(D)
        for k in range(K):
            if nk[k] < 1e-8:  # an emptied component: harmless placeholder, weight ~0
                means[k] = data.mean(axis=0)
                covs[k] = np.diag(data.var(axis=0)) + eye
                continue
            sel = resp[:, k] > 1e-6 * resp[:, k].max()
            w = resp[sel, k] / resp[sel, k].sum()
            means[k] = w @ data[sel]
            dev = data[sel] - means[k]
            covs[k] = symmetrize((dev.T * w) @ dev) + eye
        return means, covs

    @single_threaded_blas
    def eval(self, points: np.ndarray) -> NIWPrior:
        """Normal-inverse-Wishart prior for each time step.

        The cluster weights of step t are the mean responsibilities of that step's tuples;
        μ₀ and the covariance are the moments of the weighted mixture,
        Σ₀ = Σ_k w_k (Σ_k + (μ_k − μ₀)(μ_k − μ₀)ᵀ), and Φ = m Σ₀ with m = n₀ = strength.

        Args:
            points: tuples [x_t; u_t; x_{t+1}], (T, N, D) or (N, D) for a single step.

        Returns:
            NIWPrior with leading dimension T (1 for a single step).
        """
        if self._gmm is None or self._second is None:
            raise RuntimeError("GMMPrior.eval called before any update")
        points = np.asarray(points, dtype=np.float64)
        if points.ndim == 2:
            points = points[None]
        if points.ndim != 3 or points.shape[2] != self._dim:
            raise ValueError(f"points must have shape (T, N, {self._dim}), got {points.shape}")
        T, N, D = points.shape
        feats = self._features(points.reshape(T * N, D))
        w = self._gmm.predict_proba(feats).reshape(T, N, -1).mean(axis=1)  # (T, K)
        mu0 = w @ self._means
        # Σ₀ = Σ_k w_k (Σ_k + (μ_k − o)(μ_k − o)ᵀ) − (μ₀ − o)(μ₀ − o)ᵀ about the data mean o,
        # which is the mixture covariance and exactly symmetric; Φ = strength·Σ₀.
        Phi = ((self.strength * w) @ self._second).reshape(T, D, D)
        dev = mu0 - self._origin
        Phi -= self.strength * dev[:, :, None] * dev[:, None, :]
        m = np.full(T, self.strength)
        return NIWPrior(mu0=mu0, Phi=Phi, m=m, n0=m.copy())
