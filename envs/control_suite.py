"""Small control tasks with known models: where MDGPS's defaults are tested beyond SUPERball.

Each task implements the MDGPS protocol (:mod:`sb3_mdgps.mdgps.protocol`): conditions, exact
snapshots, the full state in ``info["state"]``, a quadratic cost with its derivatives.  Its
observation is not the state.  Because the dynamics are known, :func:`reference_cost` finds
the optimal cost from each start (a bounded, gradient-based trajectory optimisation on the
true model), which a learned policy is measured against.

* ``PendulumBalance-v0``, nonlinear: a torque-limited pendulum held upright from four tilted
  starts; observation ``(cos th, sin th, th_dot)``.
* ``CartPoleBalance-v0``, underactuated: a pole on a cart, only the cart pushed, brought
  upright over the origin; observation ``(x, cos th, sin th, x_dot, th_dot)``.
* ``BoundedIntegrator-v0``, bounds that bind: a 2-D double integrator whose force box is too
  small to reach the origin at the unconstrained optimum's pace; observation the state with
  sensor noise.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.optimize import minimize

#: Central-difference step of the dynamics Jacobians (the state and action are O(1)).
_FD_STEP = 1e-6


class ControlTaskEnv(gym.Env):
    """A discrete-time task ``x' = f(x, u)`` with cost ``1/2 (x - x*)^T Q (x - x*) + 1/2 u^T R u``
    per step, conditions ``starts`` and actions clipped to ``[-max_action, max_action]``.

    Subclasses set ``dX``, ``dU``, ``starts``, ``target``, ``Q``, ``R``, ``max_action`` and
    implement :meth:`dynamics` and :meth:`observe`.
    """

    metadata: dict[str, Any] = {"render_modes": []}
    dX: int
    dU: int

    def __init__(self, starts: np.ndarray, target: np.ndarray, Q: np.ndarray, R: np.ndarray,
                 max_action: np.ndarray, obs_dim: int, max_episode_steps: int = 100,
                 obs_noise: float = 0.0) -> None:
        self.starts = np.asarray(starts, dtype=np.float64)
        self.target = np.asarray(target, dtype=np.float64)
        self.Q, self.R = np.asarray(Q, dtype=np.float64), np.asarray(R, dtype=np.float64)
        self.max_action = np.broadcast_to(np.asarray(max_action, dtype=np.float64), (self.dU,))
        if not (self.max_action > 0).all():
            raise ValueError(f"max_action must be > 0, got {max_action!r}")
        if not obs_noise >= 0:
            raise ValueError(f"obs_noise must be >= 0, got {obs_noise!r}")
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps!r}")
        self.obs_noise = float(obs_noise)
        self.max_episode_steps = int(max_episode_steps)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-self.max_action.astype(np.float32),
                                           self.max_action.astype(np.float32), dtype=np.float32)
        self._x = self.starts[0].copy()
        self._t = 0

    # --- the model ------------------------------------------------------------------------
    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The next state from state ``x`` and the (clipped) action ``u``."""
        raise NotImplementedError

    def observe(self, x: np.ndarray) -> np.ndarray:
        """The noise-free observation of state ``x``."""
        raise NotImplementedError

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, -self.max_action, self.max_action)

    def jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``df/dx`` (dX, dX) and ``df/du`` (dX, dU) by central differences (inside the box)."""
        fx, fu = np.empty((self.dX, self.dX)), np.empty((self.dX, self.dU))
        for i in range(self.dX):
            e = np.zeros(self.dX)
            e[i] = _FD_STEP
            fx[:, i] = (self.dynamics(x + e, u) - self.dynamics(x - e, u)) / (2 * _FD_STEP)
        for j in range(self.dU):
            e = np.zeros(self.dU)
            e[j] = _FD_STEP
            fu[:, j] = (self.dynamics(x, u + e) - self.dynamics(x, u - e)) / (2 * _FD_STEP)
        return fx, fu

    # --- the protocol ---------------------------------------------------------------------
    @property
    def n_conditions(self) -> int:
        return len(self.starts)

    def _obs(self) -> np.ndarray:
        obs = self.observe(self._x)
        if self.obs_noise:
            obs = obs + self.obs_noise * self.np_random.standard_normal(obs.shape)
        return obs.astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        if "snapshot" in options:
            snap = options["snapshot"]
            if not (isinstance(snap, np.ndarray) and snap.shape == (self.dX,)):
                raise ValueError(f"snapshot must come from {type(self).__name__}.snapshot(), "
                                 f"got {snap!r}")
            self._x = snap.copy()
        else:
            if "condition" in options:
                c = options["condition"]
                if isinstance(c, bool) or not (isinstance(c, (int, np.integer))
                                               and 0 <= c < self.n_conditions):
                    raise ValueError(f"condition must be in [0, {self.n_conditions}), got {c!r}")
            else:
                c = int(self.np_random.integers(self.n_conditions))
            self._x = self.starts[c].copy()
        self._t = 0
        return self._obs(), {"state": self._x.copy()}

    def step(self, action: np.ndarray):
        u = np.asarray(action, dtype=np.float64).reshape(self.dU)
        if not np.isfinite(u).all():
            raise ValueError(f"action must be finite, got {u}")
        u = self.clip(u)
        cost = float(self.cost(self._x[None], u[None])[0][0])
        self._x = self.dynamics(self._x, u)
        self._t += 1
        info = {"state": self._x.copy(), "action_projected": u.astype(np.float32)}
        return self._obs(), -cost, False, self._t >= self.max_episode_steps, info

    def snapshot(self) -> np.ndarray:
        return self._x.copy()

    def cost(self, X: np.ndarray, U: np.ndarray):
        X, U = np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64)
        if X.ndim != 2 or U.ndim != 2 or X.shape[1] != self.dX or U.shape[1] != self.dU \
                or len(X) != len(U):
            raise ValueError(f"cost needs X (T, {self.dX}) and U (T, {self.dU}), "
                             f"got {X.shape} and {U.shape}")
        T, E = len(X), X - self.target
        lx, lu = E @ self.Q, U @ self.R
        l = 0.5 * (np.sum(lx * E, axis=1) + np.sum(lu * U, axis=1))
        return (l, lx, lu, np.broadcast_to(self.Q, (T, self.dX, self.dX)).copy(),
                np.broadcast_to(self.R, (T, self.dU, self.dU)).copy(),
                np.zeros((T, self.dU, self.dX)))


class PendulumBalanceEnv(ControlTaskEnv):
    """Pendulum (mass 1 kg, length 1 m, damping 0.1 N m s) held upright (theta = 0); torque
    limit 6 N m against a gravity torque of up to 4.7 N m at the starts (+-0.3, +-0.5 rad)."""

    dX, dU = 2, 1

    def __init__(self, dt: float = 0.05, max_torque: float = 6.0, **kwargs: Any) -> None:
        self.dt, self.g, self.damping = float(dt), 9.81, 0.1
        starts = [[0.3, 0.0], [-0.3, 0.0], [0.5, 0.0], [-0.5, 0.0]]
        super().__init__(starts, np.zeros(2), np.diag([10.0, 0.1]), np.array([[0.05]]),
                         max_torque, obs_dim=3, **kwargs)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        th, w = x
        acc = self.g * np.sin(th) - self.damping * w + u[0]  # m = l = 1; upright is theta = 0
        w = w + self.dt * acc
        return np.array([th + self.dt * w, w])

    def observe(self, x: np.ndarray) -> np.ndarray:
        return np.array([np.cos(x[0]), np.sin(x[0]), x[1]])


class CartPoleBalanceEnv(ControlTaskEnv):
    """Cart (1 kg) and pole (0.1 kg, 1 m to its centre of mass) balanced upright over the
    origin; only the cart is pushed (force limit 20 N): two degrees of freedom, one actuator."""

    dX, dU = 4, 1

    def __init__(self, dt: float = 0.05, max_force: float = 20.0, **kwargs: Any) -> None:
        self.dt, self.g, self.m_cart, self.m_pole, self.half = float(dt), 9.81, 1.0, 0.1, 1.0
        starts = [[0.5, 0.2, 0.0, 0.0], [-0.5, -0.2, 0.0, 0.0], [0.0, 0.3, 0.0, 0.0],
                  [0.5, -0.2, 0.0, 0.0]]
        super().__init__(starts, np.zeros(4), np.diag([1.0, 10.0, 0.1, 0.1]),
                         np.array([[0.01]]), max_force, obs_dim=5, **kwargs)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        pos, th, v, w = x
        mc, mp, ell, g = self.m_cart, self.m_pole, self.half, self.g
        s, c = np.sin(th), np.cos(th)
        tmp = (u[0] + mp * ell * w * w * s) / (mc + mp)
        th_acc = (g * s - c * tmp) / (ell * (4.0 / 3.0 - mp * c * c / (mc + mp)))
        x_acc = tmp - mp * ell * th_acc * c / (mc + mp)
        v, w = v + self.dt * x_acc, w + self.dt * th_acc
        return np.array([pos + self.dt * v, th + self.dt * w, v, w])

    def observe(self, x: np.ndarray) -> np.ndarray:
        return np.array([x[0], np.cos(x[1]), np.sin(x[1]), x[2], x[3]])


class BoundedIntegratorEnv(ControlTaskEnv):
    """A 2-D double integrator (1 kg) brought from 2-3 m away to rest at the origin with at
    most 0.5 N a component: the unconstrained optimum would push harder, so the bound binds."""

    dX, dU = 4, 2

    def __init__(self, dt: float = 0.1, max_force: float = 0.5, obs_noise: float = 0.01,
                 **kwargs: Any) -> None:
        self.dt = float(dt)
        eye, zero = np.eye(2), np.zeros((2, 2))
        self.A = np.block([[eye, dt * eye], [zero, eye]])
        self.B = np.vstack([dt * dt * eye, dt * eye])
        starts = [[2.0, 0.0, 0.0, 0.0], [-1.5, 2.0, 0.0, 0.0], [0.0, -3.0, 0.0, 0.0],
                  [-2.0, -2.0, 0.0, 0.0]]
        super().__init__(starts, np.zeros(4), np.diag([1.0, 1.0, 0.5, 0.5]), 0.1 * np.eye(2),
                         max_force, obs_dim=4, obs_noise=obs_noise, **kwargs)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.A @ x + self.B @ u

    def observe(self, x: np.ndarray) -> np.ndarray:
        return x.copy()


def policy_costs(policy: Any, env: gym.Env, horizon: int) -> np.ndarray:
    """Total cost (the negative return) of ``policy``'s deterministic actions over
    ``horizon`` steps from each condition of the protocol env ``env`` (reset with the
    condition as its seed), (C,); ``policy`` is anything with SB3's ``predict``."""
    costs = []
    for c in range(env.unwrapped.n_conditions):
        obs, _ = env.reset(seed=c, options={"condition": c})
        total = 0.0
        for _ in range(horizon):
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, *_ = env.step(action)
            total -= float(reward)
        costs.append(total)
    return np.array(costs)


def rollout_cost(env: ControlTaskEnv, x0: np.ndarray, U: np.ndarray) -> float:
    """Total cost of the action sequence ``U`` (T, dU), clipped to the box, from ``x0``."""
    x, total = np.asarray(x0, dtype=np.float64), 0.0
    for u in env.clip(np.asarray(U, dtype=np.float64)):
        total += float(env.cost(x[None], u[None])[0][0])
        x = env.dynamics(x, u)
    return total


def _ilqr(env: ControlTaskEnv, x0: np.ndarray, U: np.ndarray, iterations: int = 100
          ) -> np.ndarray:
    """iLQR on the true model from actions ``U`` (T, dU): Gauss-Newton backward passes with
    Levenberg regularisation, actions clipped to the box in the forward pass (a clipped
    action's feedback is dropped), a backtracking line search."""
    T, dX = len(U), env.dX
    mu, best = 1e-6, rollout_cost(env, x0, U)
    for _ in range(iterations):
        X = [np.asarray(x0, dtype=np.float64)]
        for u in U:
            X.append(env.dynamics(X[-1], u))
        X = np.array(X)
        _, lx, lu, lxx, luu, lux = env.cost(X[:-1], U)
        jac = [env.jacobians(X[t], U[t]) for t in range(T)]
        Vx, Vxx = np.zeros(dX), np.zeros((dX, dX))
        K, k = np.zeros((T, env.dU, dX)), np.zeros((T, env.dU))
        for t in range(T - 1, -1, -1):
            fx, fu = jac[t]
            Qx, Qu = lx[t] + fx.T @ Vx, lu[t] + fu.T @ Vx
            Qxx = lxx[t] + fx.T @ Vxx @ fx
            Quu = luu[t] + fu.T @ Vxx @ fu + mu * np.eye(env.dU)
            Qux = lux[t] + fu.T @ Vxx @ fx
            k[t], K[t] = -np.linalg.solve(Quu, Qu), -np.linalg.solve(Quu, Qux)
            Vx = Qx + K[t].T @ Quu @ k[t] + K[t].T @ Qu + Qux.T @ k[t]
            Vxx = Qxx + K[t].T @ Quu @ K[t] + K[t].T @ Qux + Qux.T @ K[t]
            Vxx = 0.5 * (Vxx + Vxx.T)
        improved = False
        for alpha in (1.0, 0.5, 0.25, 0.1, 0.03, 0.01):
            x, U_new, total = np.asarray(x0, dtype=np.float64), np.empty_like(U), 0.0
            for t in range(T):
                u = env.clip(U[t] + alpha * k[t] + K[t] @ (x - X[t]))
                U_new[t] = u
                total += float(env.cost(x[None], u[None])[0][0])
                x = env.dynamics(x, u)
            if total < best - 1e-12 * abs(best):
                U, best, improved = U_new, total, True
                break
        if not improved:
            if mu > 1e6:
                break
            mu *= 10.0
        elif best - total < 1e-10:
            break
        else:
            mu = max(mu / 10.0, 1e-9)
    return U


def _lqr_actions(env: ControlTaskEnv, x0: np.ndarray, horizon: int) -> np.ndarray:
    """The actions of the infinite-horizon LQR of the model linearised at the target, run in
    closed loop on the true model (clipped to the box): iLQR's start, already near the
    optimum of a balancing task (from zero actions the pole has fallen by the first pass)."""
    A, B = env.jacobians(env.target, np.zeros(env.dU))
    P = solve_discrete_are(A, B, env.Q, env.R)
    gain = np.linalg.solve(env.R + B.T @ P @ B, B.T @ P @ A)
    x, U = np.asarray(x0, dtype=np.float64), np.empty((horizon, env.dU))
    for t in range(horizon):
        U[t] = env.clip(-gain @ (x - env.target))
        x = env.dynamics(x, U[t])
    return U


def reference_cost(env: ControlTaskEnv, condition: int, horizon: int) -> tuple[float, np.ndarray]:
    """The optimal cost (and actions) over ``horizon`` steps from ``condition``: iLQR on the
    true model (:func:`_ilqr`) from zero actions, then bounded L-BFGS-B over the action
    sequence with the exact gradient of the true model (its adjoint recursion), which polishes
    the clipped steps.  The dynamics are deterministic, so the best open-loop sequence's cost
    is the optimal cost."""
    x0, dU = env.starts[condition], env.dU
    bounds = [(-m, m) for m in env.max_action] * horizon

    def value_and_grad(flat: np.ndarray) -> tuple[float, np.ndarray]:
        U = flat.reshape(horizon, dU)
        X = [np.asarray(x0, dtype=np.float64)]
        for u in U:
            X.append(env.dynamics(X[-1], u))
        X = np.array(X)
        l, lx, lu, *_ = env.cost(X[:-1], U)
        grad, lam = np.empty_like(U), np.zeros(env.dX)  # lam = dJ/dx_{t+1}
        for t in range(horizon - 1, -1, -1):
            fx, fu = env.jacobians(X[t], U[t])
            grad[t] = lu[t] + fu.T @ lam
            lam = lx[t] + fx.T @ lam
        return float(l.sum()), grad.ravel()

    U = _ilqr(env, x0, _lqr_actions(env, x0, horizon))
    res = minimize(value_and_grad, U.ravel(), jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": 500, "ftol": 1e-13, "gtol": 1e-9})
    if res.fun <= rollout_cost(env, x0, U):
        U = res.x.reshape(horizon, dU)
    return rollout_cost(env, x0, U), U
