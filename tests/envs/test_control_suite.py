"""The small control tasks of envs.control_suite: protocol, model and reference optimum."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the tasks)
from envs.control_suite import BoundedIntegratorEnv, reference_cost, rollout_cost
from sb3_mdgps.local import LinearDynamics, QuadraticCost, lqr
from sb3_mdgps.mdgps.protocol import check_env_protocol

TASKS = ("PendulumBalance-v0", "CartPoleBalance-v0", "BoundedIntegrator-v0")


@pytest.mark.parametrize("env_id", TASKS)
def test_tasks_pass_the_checkers_and_restore_snapshots(env_id: str) -> None:
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    raw = check_env_protocol(env)
    assert raw.n_conditions == 4
    obs, info = env.reset(seed=0, options={"condition": 2})
    assert obs.shape != info["state"].shape or env_id == "BoundedIntegrator-v0"
    snap = raw.snapshot()
    a = env.action_space.sample()
    first = env.step(a)[4]["state"]
    env.reset(options={"snapshot": snap})
    np.testing.assert_array_equal(env.step(a)[4]["state"], first)
    with pytest.raises(ValueError, match="condition"):
        env.reset(options={"condition": 4})


def test_finite_difference_jacobians_are_the_linear_model() -> None:
    env = BoundedIntegratorEnv()
    fx, fu = env.jacobians(np.array([0.3, -1.0, 0.2, 0.1]), np.array([0.1, -0.2]))
    np.testing.assert_allclose(fx, env.A, atol=1e-8)
    np.testing.assert_allclose(fu, env.B, atol=1e-8)


def _lqr_optimum(env: BoundedIntegratorEnv, x0: np.ndarray, horizon: int) -> float:
    dX, dU = env.dX, env.dU
    dyn = LinearDynamics(np.broadcast_to(np.hstack([env.A, env.B]), (horizon, dX, dX + dU)),
                         np.zeros((horizon, dX)), np.zeros((horizon, dX, dX)), x0,
                         np.zeros((dX, dX)))
    C = np.zeros((horizon, dX + dU, dX + dU))
    C[:, :dX, :dX], C[:, dX:, dX:] = env.Q, env.R
    ctrl = lqr(dyn, QuadraticCost(C, np.zeros((horizon, dX + dU)), np.zeros(horizon)))
    U, x = [], np.array(x0, dtype=float)
    for t in range(horizon):
        U.append(ctrl.K[t] @ x + ctrl.k[t])
        x = env.A @ x + env.B @ U[-1]
    return rollout_cost(env, x0, np.array(U))


def test_reference_is_the_riccati_optimum_when_the_bounds_are_loose() -> None:
    env = BoundedIntegratorEnv(max_force=1e3, obs_noise=0.0)
    for c in range(env.n_conditions):
        cost, _ = reference_cost(env, c, 40)
        assert cost == pytest.approx(_lqr_optimum(env, env.starts[c], 40), rel=1e-6)


def test_the_integrators_bounds_bind_and_cost() -> None:
    tight, loose = BoundedIntegratorEnv(), BoundedIntegratorEnv(max_force=1e3)
    cost, U = reference_cost(tight, 2, 60)
    assert np.mean(np.isclose(np.abs(U), 0.5)) > 0.2  # a fifth of the steps at the bound
    assert cost > 1.2 * reference_cost(loose, 2, 60)[0]


@pytest.mark.parametrize("env_id", ["PendulumBalance-v0", "CartPoleBalance-v0"])
def test_reference_balances_and_mirrored_starts_cost_the_same(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    costs = [reference_cost(env, c, 60)[0] for c in range(2)]  # conditions 0 and 1 mirror
    assert costs[0] == pytest.approx(costs[1], rel=1e-6)
    _, U = reference_cost(env, 0, 60)
    x = env.starts[0].copy()
    for u in U:
        x = env.dynamics(x, u)
    assert abs(x[1 if env_id.startswith("Cart") else 0]) < 0.05  # the pole upright
