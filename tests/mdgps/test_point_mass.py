"""The toy environment: exact linear dynamics, exact cost derivatives, protocol members."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from envs.point_mass import PointMassEnv
from sb3_mdgps.mdgps.protocol import check_env_protocol


def test_passes_gymnasium_checker_and_protocol() -> None:
    env = gym.make("PointMass-v0")
    check_env(env.unwrapped, skip_render_check=True)
    assert check_env_protocol(env).n_conditions == 4


def test_step_is_the_linear_model_and_reward_is_minus_cost() -> None:
    env = PointMassEnv(obs_noise=0.0)
    A, B = env.linear_model()
    _, info = env.reset(seed=0, options={"condition": 1})
    x = info["state"]
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = rng.uniform(-2, 2, 2)
        obs, r, term, trunc, info = env.step(u)
        l = env.cost(x[None], u[None])[0][0]
        np.testing.assert_allclose(info["state"], A @ x + B @ u, atol=1e-12)
        np.testing.assert_allclose(obs, info["state"], atol=1e-6)  # no noise: obs == state
        assert r == pytest.approx(-l) and not term and not trunc
        x = info["state"]


def test_drag_decays_velocity_without_force() -> None:
    env = PointMassEnv(drag=0.5, dt=0.1, mass=1.0)
    A, _ = env.linear_model()
    # v' = (1 - dt drag / m) v
    assert A[2, 2] == pytest.approx(0.95) and A[0, 2] == pytest.approx(0.095)


def test_cost_derivatives_match_finite_differences() -> None:
    env = PointMassEnv()
    rng = np.random.default_rng(1)
    X, U = rng.normal(size=(3, 4)), rng.normal(size=(3, 2))
    l, lx, lu, lxx, luu, lux = env.cost(X, U)
    h = 1e-6
    for i in range(4):
        d = np.zeros(4)
        d[i] = h
        fd = (env.cost(X + d, U)[0] - env.cost(X - d, U)[0]) / (2 * h)
        np.testing.assert_allclose(lx[:, i], fd, rtol=1e-6, atol=1e-8)
        fd2 = (env.cost(X + d, U)[1] - env.cost(X - d, U)[1]) / (2 * h)
        np.testing.assert_allclose(lxx[:, :, i], fd2, atol=1e-6)
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        fd = (env.cost(X, U + d)[0] - env.cost(X, U - d)[0]) / (2 * h)
        np.testing.assert_allclose(lu[:, j], fd, rtol=1e-6, atol=1e-8)
        fd2 = (env.cost(X, U + d)[2] - env.cost(X, U - d)[2]) / (2 * h)
        np.testing.assert_allclose(luu[:, :, j], fd2, atol=1e-6)
        fdx = (env.cost(X, U + d)[1] - env.cost(X, U - d)[1]) / (2 * h)
        np.testing.assert_allclose(lux[:, j, :], fdx, atol=1e-6)


def test_observation_is_noisy_state() -> None:
    env = PointMassEnv(obs_noise=0.05)
    errs = []
    for s in range(200):
        obs, info = env.reset(seed=s, options={"condition": 0})
        errs.append(obs - info["state"])
    std = np.std(errs, axis=0)
    np.testing.assert_allclose(std, 0.05, rtol=0.15)


def test_conditions_snapshot_and_truncation() -> None:
    env = PointMassEnv(max_episode_steps=3)
    for c, start in enumerate(env.starts):
        _, info = env.reset(options={"condition": c})
        np.testing.assert_array_equal(info["state"], np.r_[start, 0.0, 0.0])
    env.step(np.ones(2))
    snap = env.snapshot()
    _, _, _, _, after = env.step(np.ones(2))
    _, info = env.reset(options={"snapshot": snap})
    np.testing.assert_array_equal(info["state"], snap)
    _, _, _, _, again = env.step(np.ones(2))
    np.testing.assert_array_equal(again["state"], after["state"])
    truncs = [env.step(np.zeros(2))[3] for _ in range(2)]
    assert truncs == [False, True]  # the restored state started a new 3-step episode


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"starts": np.zeros((2, 3))}, "starts"),
        ({"dt": 0.0}, "dt"),
        ({"drag": -1.0}, "drag"),
        ({"action_weight": 0.0}, "action_weight"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PointMassEnv(**kwargs)


def test_bad_condition_and_snapshot_are_named() -> None:
    env = PointMassEnv()
    with pytest.raises(ValueError, match="condition"):
        env.reset(options={"condition": 4})
    with pytest.raises(ValueError, match="snapshot"):
        env.reset(options={"snapshot": "nope"})


def test_render_rgb_array_shows_the_mass() -> None:
    env = PointMassEnv(render_mode="rgb_array")
    env.reset(options={"condition": 0})  # at (1, 0): right of centre
    img = env.render()
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    rows, cols = np.nonzero(img.sum(axis=2) == 3 * 255)
    assert 46 <= cols.mean() <= 49 and 30 <= rows.mean() <= 33
    with pytest.raises(ValueError, match="render_mode"):
        PointMassEnv(render_mode="human")
