"""KL divergence between linear-Gaussian policies and the KL-constrained LQR update of the
local policies (paper, Algorithm 1 line 3 and Algorithm 2 line 10):

    p ← argmin_p E_p[Σ_t c(x_t, u_t)]  s.t.  Σ_t E_{p(x_t)}[KL(p(u_t|x_t) ‖ π(u_t|x_t))] ≤ ε.

The Lagrangian with multiplier η, divided by η, is a maximum-entropy LQR problem with cost
c/η − log π(u|x), so for fixed η the backward pass gives the solution in closed form, and η is
a scalar root-finding problem on the achieved KL, which decreases monotonically in η.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from sb3_mdgps.local._linalg import single_threaded_blas
from sb3_mdgps.local.cost import QuadraticCost
from sb3_mdgps.local.dynamics import LinearDynamics
from sb3_mdgps.local.lqr import (
    KLTerm,
    NotPositiveDefiniteError,
    backward_pass,
    check_cost_fits,
    check_policy_fits,
    forward_pass,
)
from sb3_mdgps.local.policy import LinearGaussianPolicy


def policy_kl(
    p: LinearGaussianPolicy, q: LinearGaussianPolicy, mu: np.ndarray, sigma: np.ndarray
) -> np.ndarray:
    """Per-step E_{x_t ~ N(mu_x, Σ_x)} KL(p(u|x_t) ‖ q(u|x_t)), shape (T,).

    With ΔK = K_q − K_p, Δk = k_q − k_p and P = Σ_q⁻¹ (closed form for Gaussians):
    KL_t = ½ [tr(P Σ_p) − dU + log det Σ_q − log det Σ_p + (ΔK μ + Δk)ᵀ P (ΔK μ + Δk)
    + tr(ΔKᵀ P ΔK Σ_x)].

    Args:
        p, q: policies with equal T, dX, dU.
        mu: state(-action) means (T, dX) or (T, dX+dU) as returned by :func:`forward_pass`;
            only the state part is used.
        sigma: the matching covariances (T, dX, dX) or (T, dX+dU, dX+dU).
    """
    if (p.T, p.dX, p.dU) != (q.T, q.dX, q.dU):
        raise ValueError(f"p has (T, dX, dU)={(p.T, p.dX, p.dU)}, q has {(q.T, q.dX, q.dU)}")
    T, dX, dU = p.T, p.dX, p.dU
    mu = np.asarray(mu, dtype=np.float64)
    sigma = np.asarray(sigma, dtype=np.float64)
    if mu.ndim != 2 or mu.shape[0] != T or mu.shape[1] < dX:
        raise ValueError(f"mu must have shape (T={T}, >= dX={dX}), got {mu.shape}")
    if sigma.shape != (T, mu.shape[1], mu.shape[1]):
        raise ValueError(
            f"sigma must have shape {(T, mu.shape[1], mu.shape[1])}, got {sigma.shape}"
        )
    mx, Sx = mu[:, :dX], sigma[:, :dX, :dX]
    P = q.precision
    dK = q.K - p.K
    dm = np.einsum("tux,tx->tu", dK, mx) + (q.k - p.k)
    trace_cov = np.einsum("tij,tji->t", P, p.cov)
    mahal = np.einsum("ti,tij,tj->t", dm, P, dm)
    trace_x = np.einsum("tij,tjk,tki->t", np.swapaxes(dK, 1, 2) @ P, dK, Sx)
    kl = 0.5 * (trace_cov - dU + q.log_det_cov - p.log_det_cov + mahal + trace_x)
    return np.maximum(kl, 0.0)  # exact KL is >= 0; clip round-off


def kl_penalty(reference: LinearGaussianPolicy) -> tuple[np.ndarray, np.ndarray]:
    """Quadratic form of −log π(u|x) up to a constant, over y = [x; u]:
    PKLm = [[KᵀPK, −KᵀP], [−PK, P]], PKLv = [KᵀPk; −Pk], P = Σ_π⁻¹.

    Returns:
        PKLm (T, dX+dU, dX+dU), PKLv (T, dX+dU).
    """
    K, k, P = reference.K, reference.k, reference.precision
    PK = P @ K
    KtP = np.swapaxes(PK, 1, 2)
    Pk = np.einsum("tij,tj->ti", P, k)
    top = np.concatenate([KtP @ K, -KtP], axis=2)
    bottom = np.concatenate([-PK, P], axis=2)
    PKLm = np.concatenate([top, bottom], axis=1)
    PKLv = np.concatenate([np.einsum("tji,tj->ti", K, Pk), -Pk], axis=1)
    return PKLm, PKLv


def reference_penalty(reference: LinearGaussianPolicy) -> KLTerm:
    """The penalty −log π(u|x) of ``reference`` in the form :func:`backward_pass` takes."""
    return KLTerm(reference.K, reference.k, reference.precision, *kl_penalty(reference))


def _check_search(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    reference: LinearGaussianPolicy,
    kl_bound: float,
    eta_min: float,
    eta_max: float,
    kl_tol: float,
    max_passes: int,
) -> None:
    """The argument checks the two η searches share; a ValueError names the bad value."""
    check_cost_fits(dynamics, cost)
    check_policy_fits(dynamics, reference, "reference")
    if not (math.isfinite(kl_bound) and kl_bound > 0):
        raise ValueError(f"kl_bound must be a finite positive number, got {kl_bound}")
    if not 0 < eta_min < eta_max or not math.isfinite(eta_max):
        raise ValueError(f"need 0 < eta_min < eta_max < inf, got {eta_min}, {eta_max}")
    if not 0 < kl_tol < 1:
        raise ValueError(f"kl_tol must be in (0, 1), got {kl_tol}")
    if max_passes < 2:
        raise ValueError(f"max_passes must be >= 2, got {max_passes}")


@dataclass(frozen=True)
class KLConstrainedSolution:
    """Outcome of :func:`solve_kl_constrained`.

    Attributes:
        policy: the new policy.
        eta: its Lagrange multiplier η (a (T,) array of η_t under per-step bounds).
        kl: its total KL divergence from the reference over the horizon.
        n_passes: backward passes spent (one per η tried).
        status: "converged" (|KL − ε| ≤ kl_tol·ε), "slack" (KL < ε even at eta_min),
            "max_passes" (out of passes: the best solution with KL ≤ ε found, or the
            reference itself if none was) or "eta_max" (KL > ε even at eta_max; the
            reference itself is returned).
    """

    policy: LinearGaussianPolicy
    eta: float | np.ndarray
    kl: float
    n_passes: int
    status: str


def kl_constrained_lqr(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    reference: LinearGaussianPolicy,
    kl_bound: float,
    *,
    eta0: float = 1.0,
    eta_min: float = 1e-8,
    eta_max: float = 1e16,
    kl_tol: float = 0.1,
    max_passes: int = 50,
    discount: float = 1.0,
) -> tuple[LinearGaussianPolicy, float, float]:
    """Minimise the expected cost under ``dynamics`` subject to a bound on the KL divergence
    from ``reference`` summed over the horizon; :func:`solve_kl_constrained` describes the
    method and the arguments.

    Returns:
        (policy, eta, kl): the new policy, its η and its total KL from ``reference``.
    """
    sol = solve_kl_constrained(
        dynamics,
        cost,
        reference,
        kl_bound,
        eta0=eta0,
        eta_min=eta_min,
        eta_max=eta_max,
        kl_tol=kl_tol,
        max_passes=max_passes,
        discount=discount,
    )
    return sol.policy, sol.eta, sol.kl


@single_threaded_blas
def solve_kl_constrained(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    reference: LinearGaussianPolicy,
    kl_bound: float,
    *,
    eta0: float = 1.0,
    eta_min: float = 1e-8,
    eta_max: float = 1e16,
    kl_tol: float = 0.1,
    max_passes: int = 50,
    discount: float = 1.0,
) -> KLConstrainedSolution:
    """Minimise the expected cost under ``dynamics`` subject to a bound on the KL divergence
    from ``reference`` summed over the horizon, KL measured under the new policy's own
    forward-pass marginals.

    For a given η the solution is the maximum-entropy LQR policy of the cost
    c/η − log π (:func:`kl_penalty`). η is searched in log space: starting from ``eta0`` (warm
    start), a geometric bracket with doubling steps is grown until it holds KL above and
    below the bound, then narrowed by Illinois regula falsi on log KL (which is close to
    linear in log η) or by bisection where one end is infeasible. A non-positive-definite Quu
    counts as "KL too large": η is raised and the pass rerun, so it never raises.

    Args:
        dynamics, cost: the model; cost over y = [x; u] with the dynamics' T.
        reference: the policy to stay close to (the linearised global policy in MDGPS).
        kl_bound: ε > 0, total KL over the horizon (the reference uses base_kl_step·mult·T).
        eta0: initial η (e.g. the previous iteration's).
        eta_min, eta_max: search range of η.
        kl_tol: converged when |KL − ε| ≤ kl_tol·ε.
        max_passes: maximum number of backward passes (one per η tried).
        discount: γ of the backward pass (:func:`~sb3_mdgps.local.lqr.backward_pass`).  With
            a linear cost the update leaves the reference's gains alone and only shifts its
            offsets k_t by the model's cost-to-go gradient; through a fitted closed loop
            that grows (spectral radius > 1) that gradient, and so the whole KL budget, piles
            up on the first steps.  γ < 1 spreads it back over the horizon.

    Returns:
        The solution. If even ``eta_min`` leaves the bound slack (KL < ε), that solution is
        returned (the cost dominates and the mean controller is the LQR one). If the search
        does not converge, the best feasible (KL ≤ ε) solution found is returned with a
        RuntimeWarning.
    """
    _check_search(dynamics, cost, reference, kl_bound, eta_min, eta_max, kl_tol, max_passes)
    if not eta0 > 0:
        raise ValueError(f"eta0 must be > 0, got {eta0}")

    term = reference_penalty(reference)
    Cm, cv = cost.Cm, cost.cv
    s_min, s_max = math.log(eta_min), math.log(eta_max)
    log_bound = math.log(kl_bound)
    evals = 0

    def solve(s: float) -> tuple[LinearGaussianPolicy | None, float]:
        """Policy and total KL at η = exp(s); (None, inf) when Quu is not PD."""
        nonlocal evals
        evals += 1
        eta = math.exp(s)
        try:
            K, k, cov = backward_pass(
                dynamics.Fm, dynamics.fv, Cm / eta, cv / eta, term, discount=discount
            )
            policy = LinearGaussianPolicy(K, k, cov)
        except (NotPositiveDefiniteError, ValueError):
            return None, math.inf
        mu, sigma = forward_pass(dynamics, policy)
        kl = float(policy_kl(policy, reference, mu, sigma).sum())
        return (policy, kl) if math.isfinite(kl) else (None, math.inf)

    def converged(kl: float) -> bool:
        return abs(kl - kl_bound) <= kl_tol * kl_bound

    # Bracket: lo has KL > ε (or is infeasible), hi has KL <= ε.
    s = min(max(math.log(eta0), s_min), s_max)
    pol, kl = solve(s)
    if pol is not None and converged(kl):
        return KLConstrainedSolution(pol, math.exp(s), kl, evals, "converged")
    lo = hi = None  # (s, policy, kl)
    step = math.log(10.0)
    if kl > kl_bound:
        lo = (s, pol, kl)
        while hi is None:
            if lo[0] >= s_max or evals >= max_passes:
                break
            s = min(lo[0] + step, s_max)
            step *= 2.0
            pol, kl = solve(s)
            if pol is not None and converged(kl):
                return KLConstrainedSolution(pol, math.exp(s), kl, evals, "converged")
            if kl > kl_bound:
                lo = (s, pol, kl)
            else:
                hi = (s, pol, kl)
        if hi is None:
            # KL → 0 as η → ∞ (the limit solution is the reference itself), so only a
            # degenerate reference or a tiny pass budget gets here; fall back to that limit.
            status = "eta_max" if lo[0] >= s_max else "max_passes"
            warnings.warn(
                f"KL still above the bound {kl_bound:.3g} at eta={math.exp(lo[0]):.3g} after "
                f"{evals} passes; returning the reference policy",
                RuntimeWarning,
                stacklevel=2,
            )
            return KLConstrainedSolution(reference, eta_max, 0.0, evals, status)
    else:
        hi = (s, pol, kl)
        while lo is None:
            if hi[0] <= s_min:
                return KLConstrainedSolution(hi[1], math.exp(hi[0]), hi[2], evals, "slack")
            if evals >= max_passes:
                break
            s = max(hi[0] - step, s_min)
            step *= 2.0
            pol, kl = solve(s)
            if pol is not None and converged(kl):
                return KLConstrainedSolution(pol, math.exp(s), kl, evals, "converged")
            if kl > kl_bound:
                lo = (s, pol, kl)
            else:
                hi = (s, pol, kl)

    # Narrow the bracket on g(s) = log KL(s) − log ε, decreasing in s.
    if lo is None:  # out of passes while bracketing downwards
        lo = (s_min, None, math.inf)
    side = 0  # which end was kept last time (Illinois down-weighting)
    g_lo = math.log(lo[2]) - log_bound if lo[1] is not None else math.inf
    g_hi = math.log(max(hi[2], 1e-300)) - log_bound
    while evals < max_passes:
        if math.isfinite(g_lo):
            s = (lo[0] * g_hi - hi[0] * g_lo) / (g_hi - g_lo)
            # Keep strictly inside; fall back to bisection if the secant sticks to an end.
            width = hi[0] - lo[0]
            s = min(max(s, lo[0] + 0.01 * width), hi[0] - 0.01 * width)
        else:
            s = 0.5 * (lo[0] + hi[0])
        pol, kl = solve(s)
        if pol is not None and converged(kl):
            return KLConstrainedSolution(pol, math.exp(s), kl, evals, "converged")
        if kl > kl_bound:
            lo = (s, pol, kl)
            g_lo = math.log(kl) - log_bound if pol is not None else math.inf
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            hi = (s, pol, kl)
            g_hi = math.log(max(kl, 1e-300)) - log_bound
            if side == 1 and math.isfinite(g_lo):
                g_lo *= 0.5
            side = 1
    warnings.warn(
        f"eta search stopped after {evals} passes with KL {hi[2]:.3g} (bound {kl_bound:.3g})",
        RuntimeWarning,
        stacklevel=2,
    )
    return KLConstrainedSolution(hi[1], math.exp(hi[0]), hi[2], evals, "max_passes")


@single_threaded_blas
def solve_kl_constrained_per_step(
    dynamics: LinearDynamics,
    cost: QuadraticCost,
    reference: LinearGaussianPolicy,
    kl_bound: float,
    *,
    eta0: float | np.ndarray = 1.0,
    eta_min: float = 1e-8,
    eta_max: float = 1e16,
    kl_tol: float = 0.1,
    max_passes: int = 50,
    discount: float = 1.0,
) -> KLConstrainedSolution:
    """Like :func:`solve_kl_constrained`, with a bound on each step's KL instead of their
    sum: E_{p(x_t)} KL(p(u_t|x_t) ‖ π(u_t|x_t)) ≤ ε for every t, one multiplier η_t per step
    (the reference GPS code's ``cons_per_step``).

    Under the total bound a cost-to-go gradient that grows backwards through the fitted
    closed loop puts the whole budget on a segment's first steps and leaves the rest where
    the reference is; here every step may move by ε.  The multipliers are updated in log
    space, log η_t += ½ log(KL_t / ε): where the steps decouple (a cost linear in the state,
    no action cost, so the update only shifts the offsets and KL_t ∝ η_t⁻²) that is exact
    and the search converges in two passes; otherwise it is a fixed-point step, halved for a
    step each time its excess changes sign.  A
    non-positive-definite Quu at step t raises η_t (and the earlier steps', which that pass
    did not reach) tenfold, and η_t never returns to that value.

    Args:
        kl_bound: ε > 0, the bound on each step's KL.
        eta0: initial multipliers, a scalar or (T,) (e.g. the previous iteration's).
        kl_tol: converged when every step has |KL_t − ε| ≤ kl_tol·ε, or KL_t < ε with η_t
            at ``eta_min``.
        Others as in :func:`solve_kl_constrained`.

    Returns:
        The solution; ``eta`` is then the (T,) array of multipliers and ``kl`` the total KL.
        Out of passes, the solution found that exceeds ε least (and then leaves the least
        of it unused) is returned with status "max_passes" and a RuntimeWarning.
    """
    _check_search(dynamics, cost, reference, kl_bound, eta_min, eta_max, kl_tol, max_passes)
    T = dynamics.T
    eta0 = np.broadcast_to(np.asarray(eta0, dtype=np.float64), (T,))
    if not np.all(eta0 > 0):
        raise ValueError(f"eta0 must be > 0, got {eta0}")

    term = reference_penalty(reference)
    s_min, s_max = math.log(eta_min), math.log(eta_max)
    s = np.clip(np.log(eta0), s_min, s_max)
    rate = np.full(T, 0.5)  # exact where KL_t ∝ η_t⁻²
    floor = np.full(T, s_min)  # log η_t known to leave Quu not positive definite
    g_prev: np.ndarray | None = None
    # (score, policy, eta, total KL, worst KL_t): the least excess over the bound, then the
    # least unused budget at steps not already at eta_min
    best: tuple[tuple[float, float], LinearGaussianPolicy, np.ndarray, float, float] | None
    best = None
    for n_pass in range(1, max_passes + 1):
        try:
            K, k, cov = backward_pass(
                dynamics.Fm,
                dynamics.fv,
                cost.Cm,
                cost.cv,
                term,
                discount=discount,
                eta=np.exp(s),
            )
        except NotPositiveDefiniteError as err:
            # η_t is too small: never go back below it.  The pass stopped at t, so the
            # earlier steps are untested; raise them alike so the next pass reaches them.
            floor[err.t] = max(floor[err.t], s[err.t])
            s[: err.t + 1] = np.minimum(s[: err.t + 1] + math.log(10.0), s_max)
            continue
        policy = LinearGaussianPolicy(K, k, cov)
        mu, sigma = forward_pass(dynamics, policy)
        kl_t = policy_kl(policy, reference, mu, sigma)
        if not np.all(np.isfinite(kl_t)):
            s = np.minimum(s + math.log(10.0), s_max)
            continue
        ratio = kl_t / kl_bound
        unused = np.where(s > s_min, np.maximum(1.0 - ratio, 0.0), 0.0)
        score = (max(float(ratio.max()) - 1.0 - kl_tol, 0.0), float(unused.mean()))
        if best is None or score < best[0]:
            best = (score, policy, np.exp(s), float(kl_t.sum()), float(kl_t.max()))
        slack_at_min = (kl_t < kl_bound) & (s <= s_min)
        if np.all((np.abs(kl_t - kl_bound) <= kl_tol * kl_bound) | slack_at_min):
            return KLConstrainedSolution(policy, np.exp(s), float(kl_t.sum()), n_pass, "converged")
        g = np.log(np.maximum(kl_t, 1e-300)) - math.log(kl_bound)
        if g_prev is not None:  # a step whose excess changed sign overshot: damp it
            rate = np.where(g * g_prev < 0, 0.5 * rate, rate)
        s, g_prev = np.clip(s + rate * g, floor + 0.01 * (floor > s_min), s_max), g
    if best is None:
        warnings.warn(
            f"no pass had a positive-definite Quu in {max_passes} passes; returning the "
            "reference policy",
            RuntimeWarning,
            stacklevel=2,
        )
        return KLConstrainedSolution(reference, np.full(T, eta_max), 0.0, max_passes, "eta_max")
    warnings.warn(
        f"per-step eta search stopped after {max_passes} passes, worst step KL "
        f"{best[4]:.3g} (bound {kl_bound:.3g})",
        RuntimeWarning,
        stacklevel=2,
    )
    return KLConstrainedSolution(best[1], best[2], best[3], max_passes, "max_passes")
