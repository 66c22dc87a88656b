"""Finite-horizon linear-quadratic-Gaussian control on time-varying models: the forward pass
(state-action marginals) and the backward (Riccati) pass that the LQR-based update of the
local policies is built on (paper, Section III.B; Levine & Abbeel 2014)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_mdgps.local._linalg import single_threaded_blas, symmetrize
from sb3_mdgps.local.cost import QuadraticCost
from sb3_mdgps.local.dynamics import LinearDynamics
from sb3_mdgps.local.policy import LinearGaussianPolicy


class NotPositiveDefiniteError(np.linalg.LinAlgError):
    """The action Hessian Quu of the Q-function is not positive definite at step ``t``."""

    def __init__(self, t: int, min_eig: float) -> None:
        super().__init__(
            f"Quu at time step {t} is not positive definite (smallest eigenvalue {min_eig:.3g})"
        )
        self.t = t
        self.min_eig = min_eig


def check_policy_fits(dynamics: LinearDynamics, policy: LinearGaussianPolicy, what: str) -> None:
    """Raise a ValueError naming ``what`` unless ``policy`` has the dynamics' T, dX, dU."""
    got, want = (policy.T, policy.dX, policy.dU), (dynamics.T, dynamics.dX, dynamics.dU)
    if got != want:
        raise ValueError(f"{what} has (T, dX, dU)={got}, dynamics has {want}")


def check_cost_fits(dynamics: LinearDynamics, cost: QuadraticCost) -> None:
    """Raise a ValueError unless ``cost`` has the dynamics' T and dX + dU."""
    got, want = (cost.T, cost.dim), (dynamics.T, dynamics.dX + dynamics.dU)
    if got != want:
        raise ValueError(f"cost has (T, dX+dU)={got}, dynamics has {want}")


@single_threaded_blas
def forward_pass(
    dynamics: LinearDynamics, policy: LinearGaussianPolicy
) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian marginals of y_t = [x_t; u_t] when ``policy`` runs on ``dynamics``.

    Returns:
        mu: (T, dX+dU) means; sigma: (T, dX+dU, dX+dU) covariances, for t = 0 .. T-1.
    """
    check_policy_fits(dynamics, policy, "policy")
    T, dX, dU = dynamics.T, dynamics.dX, dynamics.dU
    mu = np.empty((T, dX + dU))
    sigma = np.empty((T, dX + dU, dX + dU))
    mx, Sx = dynamics.x0_mean.copy(), dynamics.x0_cov.copy()
    for t in range(T):
        K = policy.K[t]
        KS = K @ Sx
        mu[t, :dX] = mx
        mu[t, dX:] = K @ mx + policy.k[t]
        sigma[t, :dX, :dX] = Sx
        sigma[t, dX:, :dX] = KS
        sigma[t, :dX, dX:] = KS.T
        sigma[t, dX:, dX:] = KS @ K.T + policy.cov[t]
        if t + 1 < T:
            F = dynamics.Fm[t]
            mx = F @ mu[t] + dynamics.fv[t]
            Sx = symmetrize(F @ sigma[t] @ F.T + dynamics.cov[t])
    return mu, sigma


@dataclass(frozen=True)
class KLTerm:
    """The penalty −log π(u|x) of a reference policy π, u ~ N(K x + k, P⁻¹), as used by
    :func:`backward_pass`: gains K (T, dU, dX), k (T, dU), precisions P (T, dU, dU) and the
    same penalty as a quadratic over y = [x; u], Cm (T, dX+dU, dX+dU), cv (T, dX+dU)
    (see :func:`~sb3_mdgps.local.kl.kl_penalty`)."""

    K: np.ndarray
    k: np.ndarray
    P: np.ndarray
    Cm: np.ndarray
    cv: np.ndarray


def backward_pass(
    Fm: np.ndarray,
    fv: np.ndarray,
    Cm: np.ndarray,
    cv: np.ndarray,
    kl_term: KLTerm | None = None,
    discount: float = 1.0,
    eta: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dynamic programming for the maximum-entropy LQR problem min E[Σ c_t] − Σ H(p(u_t|x_t)),
    with c_t the quadratic (Cm, cv) plus, if given, the penalty ``kl_term`` −log π(u|x).
    ``discount`` γ ≤ 1 weighs the value of the next step: Q = C_t + γ Fm_tᵀ V_{t+1} Fm_t.

    With Q_t(y) = ½ yᵀ Q y + qᵀ y the state-action value, Q = C_t + Fm_tᵀ V_{t+1} Fm_t and
    q = c_t + Fm_tᵀ (V_{t+1} fv_t + v_{t+1}), the optimal policy is
    u ~ N(−Quu⁻¹ (Qux x + qu), Quu⁻¹) (V_T = 0: no cost on the final state).

    The value is formed as V_t = Mᵀ Q' M + ΔKᵀ P ΔK with M = [I; K], Q' the part of Q
    without the penalty and ΔK = K − K_π (v_t likewise), rather than Qxx − Qxu Quu⁻¹ Qux.
    The two are equal, but the latter cancels large terms when the policy is pinned to π
    (large η or a sharp π), and the round-off it leaves grows through an unstable closed
    loop until Quu stops being positive definite; the former stays positive semi-definite
    whenever Q' is.

    Args:
        Fm (T, dX, dX+dU), fv (T, dX): dynamics; Cm (T, dX+dU, dX+dU), cv (T, dX+dU): cost.
        kl_term: optional penalty of a reference policy.
        discount: γ in (0, 1]; 1 is the undiscounted problem.
        eta: optional (T,) multipliers η_t > 0 of a KL penalty weighted per step: the
            problem is then min E[Σ c_t + η_t KL_t(p ‖ π)], the cost given unscaled, each
            step's Q divided by its own η_t to choose the action and the value carried back
            in cost units (V_t = η_t times the scaled value).  A constant η equals passing
            Cm/η, cv/η without it.

    Returns:
        K (T, dU, dX), k (T, dU), cov (T, dU, dU).

    Raises:
        NotPositiveDefiniteError: when Quu is not positive definite at some step.
    """
    if not 0.0 < discount <= 1.0:
        raise ValueError(f"discount must be in (0, 1], got {discount!r}")
    T, dX, dXU = Fm.shape
    if eta is not None:
        eta = np.asarray(eta, dtype=np.float64)
        if eta.shape != (T,) or not np.all(np.isfinite(eta)) or not np.all(eta > 0):
            raise ValueError(f"eta must be {T} finite values > 0, got shape {eta.shape}")
        if kl_term is None:
            raise ValueError("eta weighs a KL penalty: pass kl_term with it")
    dU = dXU - dX
    K = np.empty((T, dU, dX))
    k = np.empty((T, dU))
    cov = np.empty((T, dU, dU))
    V = np.zeros((dX, dX))
    v = np.zeros(dX)
    eye = np.eye(dU)
    M = np.zeros((dXU, dX))
    M[:dX] = np.eye(dX)
    for t in range(T - 1, -1, -1):
        F = Fm[t]
        FtV = F.T @ (discount * V)
        Q_rest = symmetrize(Cm[t] + FtV @ F)
        q_rest = cv[t] + FtV @ fv[t] + discount * (F.T @ v)
        scale = 1.0
        if eta is not None:  # choose u in units of this step's penalty, carry V in cost units
            scale = float(eta[t])
            Q_rest, q_rest = Q_rest / scale, q_rest / scale
        if kl_term is None:
            Q, q = Q_rest, q_rest
        else:
            Q, q = Q_rest + kl_term.Cm[t], q_rest + kl_term.cv[t]
        Quu, Qux, qu = Q[dX:, dX:], Q[dX:, :dX], q[dX:]
        try:
            L = np.linalg.cholesky(Quu)
        except np.linalg.LinAlgError:
            raise NotPositiveDefiniteError(t, float(np.linalg.eigvalsh(Quu)[0])) from None
        # Quu⁻¹ [Qux, qu, I] through the triangular factor.
        rhs = np.linalg.solve(L, np.column_stack([Qux, qu, eye]))
        L_inv = rhs[:, dX + 1 :]
        sol = L_inv.T @ rhs
        K[t] = -sol[:, :dX]
        k[t] = -sol[:, dX]
        cov[t] = symmetrize(sol[:, dX + 1 :])
        M[dX:] = K[t]
        QM = Q_rest @ M
        V = M.T @ QM
        v = M.T @ (Q_rest[:, dX:] @ k[t] + q_rest)
        if kl_term is not None:
            dK = K[t] - kl_term.K[t]
            PdK = kl_term.P[t] @ dK
            V += dK.T @ PdK
            v += PdK.T @ (k[t] - kl_term.k[t])
        V = symmetrize(V) * scale
        v = v * scale
    return K, k, cov


@single_threaded_blas
def lqr(dynamics: LinearDynamics, cost: QuadraticCost) -> LinearGaussianPolicy:
    """Finite-horizon LQR: the mean is the optimal time-varying affine controller and the
    covariance Quu⁻¹ is the maximum-entropy solution.

    Raises:
        NotPositiveDefiniteError: if Quu is not positive definite at some step (e.g. a cost
            without curvature in u); :func:`kl_constrained_lqr` handles that case.
    """
    check_cost_fits(dynamics, cost)
    K, k, cov = backward_pass(dynamics.Fm, dynamics.fv, cost.Cm, cost.cv)
    return LinearGaussianPolicy(K, k, cov)
