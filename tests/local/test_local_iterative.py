"""Sample → fit → KL-constrained LQR on a nonlinear system reaches the model-based optimum
(issue 3, fifth proof).

The system is a 2-D point mass with quadratic air drag, state [position, velocity], force
input, driven to a goal under a quadratic cost. The reference optimum is iterative LQR with
the exact linearisation of the true dynamics, with a backtracking line search.
"""

from __future__ import annotations

import numpy as np

from sb3_mdgps.local import (
    LinearDynamics,
    LinearGaussianPolicy,
    QuadraticCost,
    fit_dynamics,
    kl_constrained_lqr,
    lqr,
)

DT = 0.1  # s
DRAG = 2.0  # 1/m: dv/dt = u - DRAG |v| v
T, DX, DU = 30, 4, 2
GOAL = np.array([1.0, -0.5, 0.0, 0.0])
WX = np.diag([1.0, 1.0, 0.1, 0.1])
WU = 0.05 * np.eye(DU)
X0 = np.zeros(DX)


def step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Semi-implicit Euler step of the point mass with drag, batched over leading axes."""
    p, v = x[..., :2], x[..., 2:]
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    v_next = v + DT * (u - DRAG * speed * v)
    return np.concatenate([p + DT * v_next, v_next], axis=-1)


def jacobians(x: np.ndarray, u: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians of ``step`` at (x, u)."""
    A = np.column_stack([(step(x + e, u) - step(x - e, u)) / (2 * eps) for e in eps * np.eye(DX)])
    B = np.column_stack([(step(x, u + e) - step(x, u - e)) / (2 * eps) for e in eps * np.eye(DU)])
    return A, B


def task_cost() -> QuadraticCost:
    C = np.zeros((DX + DU, DX + DU))
    C[:DX, :DX], C[DX:, DX:] = WX, WU
    cv = np.concatenate([-WX @ GOAL, np.zeros(DU)])
    return QuadraticCost(
        np.broadcast_to(C, (T, DX + DU, DX + DU)),
        np.broadcast_to(cv, (T, DX + DU)),
        np.full(T, 0.5 * GOAL @ WX @ GOAL),
    )


def cost_derivatives(X: np.ndarray, U: np.ndarray):
    """The task cost in the environment protocol's (l, lx, lu, lxx, luu, lux) form."""
    l = 0.5 * np.einsum("ti,ij,tj->t", X - GOAL, WX, X - GOAL) + 0.5 * np.einsum(
        "ti,ij,tj->t", U, WU, U
    )
    n = X.shape[0]
    return (
        l,
        (X - GOAL) @ WX,
        U @ WU,
        np.broadcast_to(WX, (n, DX, DX)),
        np.broadcast_to(WU, (n, DU, DU)),
        np.zeros((n, DU, DX)),
    )


def rollout(policy: LinearGaussianPolicy, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trajectories X (N, T+1, dX), U (N, T, dU) on the true system for noise (N, T, dU)."""
    n = noise.shape[0]
    X = np.empty((n, T + 1, DX))
    U = np.empty((n, T, DU))
    X[:, 0] = X0
    for t in range(T):
        U[:, t] = policy.act(t, X[:, t], noise=noise[:, t])
        X[:, t + 1] = step(X[:, t], U[:, t])
    return X, U


def mean_cost(policy: LinearGaussianPolicy, cost: QuadraticCost) -> float:
    X, U = rollout(policy, np.zeros((1, T, DU)))
    return float(cost.evaluate(X[0, :T], U[0]).sum())


def ilqr_optimum(cost: QuadraticCost) -> float:
    """Iterative LQR with the true linearised model (the optimum to reach)."""
    policy = LinearGaussianPolicy.constant(T, DX, DU)
    best = mean_cost(policy, cost)
    for _ in range(100):
        X, U = rollout(policy, np.zeros((1, T, DU)))
        x, u = X[0], U[0]
        Fm, fv = np.empty((T, DX, DX + DU)), np.empty((T, DX))
        for t in range(T):
            A, B = jacobians(x[t], u[t])
            Fm[t] = np.hstack([A, B])
            fv[t] = step(x[t], u[t]) - A @ x[t] - B @ u[t]
        model = LinearDynamics(Fm, fv, np.zeros((T, DX, DX)), X0, np.zeros((DX, DX)))
        new = lqr(model, cost)
        Kx = np.einsum("tij,tj->ti", new.K, x[:T])
        for alpha in (1.0, 0.5, 0.25, 0.1, 0.05):
            candidate = LinearGaussianPolicy(new.K, u + alpha * (Kx + new.k - u) - Kx, new.cov)
            value = mean_cost(candidate, cost)
            if value < best:
                break
        if value >= best - 1e-12:
            return best
        best, policy = value, candidate
    return best


def test_sample_fit_kl_lqr_reaches_model_based_optimum() -> None:
    cost = task_cost()
    optimum = ilqr_optimum(cost)
    assert optimum < 0.5 * mean_cost(LinearGaussianPolicy.constant(T, DX, DU), cost)

    rng = np.random.default_rng(0)
    policy = LinearGaussianPolicy.constant(T, DX, DU, variance=1.0)
    eta, ratios = 1.0, []
    for _ in range(8):
        X, U = rollout(policy, rng.standard_normal((20, T, DU)))
        dynamics = fit_dynamics(X, U)
        model_cost = QuadraticCost.from_samples(X, U, cost_derivatives)
        policy, eta, _ = kl_constrained_lqr(dynamics, model_cost, policy, 0.5 * T, eta0=eta)
        ratios.append(mean_cost(policy, cost) / optimum)
    ratios = np.array(ratios)
    assert np.all(ratios >= 1.0 - 1e-9), ratios  # nothing beats the optimum
    assert np.argmax(ratios <= 1.05) <= 4 and ratios.min() <= 1.05, ratios
    assert ratios[-1] <= 1.05, ratios
