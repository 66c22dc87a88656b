"""The MDGPS cost of SUPERball and its analytic derivatives; the Table I scenario presets."""

import numpy as np
import pytest

from envs.superball.cost import VelocityCost
from envs.superball.scenarios import PRESETS, Scenario, make_scenario
from envs.superball.state import MOTOR_POS, NODE_VEL, STATE_DIM


def _states(T: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(T, STATE_DIM))


def test_cost_is_negative_weighted_com_velocity_along_heading():
    X = np.zeros((2, STATE_DIM))
    X[0, NODE_VEL] = np.tile([0.4, -2.0, 3.0], 12)  # COM velocity (0.4, -2, 3)
    X[1, NODE_VEL] = np.tile([-1.0, 0.0, 0.0], 12)
    X[:, MOTOR_POS] = 20.0  # motors do not enter the cost
    l, *_ = VelocityCost()(X, np.zeros((2, 12)))
    np.testing.assert_allclose(l, [-25.0 * 0.4, 25.0])


def test_action_penalty():
    U = np.full((1, 12), 0.5)
    l, _, lu, _, luu, _ = VelocityCost(velocity_weight=0.0, action_weight=2.0)(
        np.zeros((1, STATE_DIM)), U
    )
    assert l[0] == pytest.approx(0.5 * 2.0 * 12 * 0.25)
    np.testing.assert_allclose(lu, 2.0 * U)
    np.testing.assert_allclose(luu[0], 2.0 * np.eye(12))


@pytest.mark.parametrize("action_weight", [0.0, 0.3])
def test_derivatives_match_finite_differences(action_weight):
    cost = VelocityCost(velocity_weight=25.0, action_weight=action_weight)
    T = 3
    X, U = _states(T), np.random.default_rng(1).uniform(-1, 1, size=(T, 12))
    l, lx, lu, lxx, luu, lux = cost(X, U)
    assert l.shape == (T,) and lx.shape == (T, 96) and lu.shape == (T, 12)
    assert lxx.shape == (T, 96, 96) and luu.shape == (T, 12, 12) and lux.shape == (T, 12, 96)
    eps = 1e-6
    for i in range(STATE_DIM):
        dX = np.zeros_like(X)
        dX[:, i] = eps
        fd = (cost(X + dX, U)[0] - cost(X - dX, U)[0]) / (2 * eps)
        np.testing.assert_allclose(lx[:, i], fd, atol=1e-6)
        fd_lx = (cost(X + dX, U)[1] - cost(X - dX, U)[1]) / (2 * eps)
        np.testing.assert_allclose(lxx[:, :, i], fd_lx, atol=1e-6)
        fd_lu = (cost(X + dX, U)[2] - cost(X - dX, U)[2]) / (2 * eps)
        np.testing.assert_allclose(lux[:, :, i], fd_lu, atol=1e-6)
    for j in range(12):
        dU = np.zeros_like(U)
        dU[:, j] = eps
        fd = (cost(X, U + dU)[0] - cost(X, U - dU)[0]) / (2 * eps)
        np.testing.assert_allclose(lu[:, j], fd, atol=1e-6)
        fd_lu = (cost(X, U + dU)[2] - cost(X, U - dU)[2]) / (2 * eps)
        np.testing.assert_allclose(luu[:, :, j], fd_lu, atol=1e-6)


def test_cost_bad_shapes_are_named():
    cost = VelocityCost()
    with pytest.raises(ValueError, match=r"X must have shape \(T, 96\), got \(3, 95\)"):
        cost(np.zeros((3, 95)), np.zeros((3, 12)))
    with pytest.raises(ValueError, match=r"U must have shape \(T, 12\), got \(12,\)"):
        cost(np.zeros((1, 96)), np.zeros(12))
    with pytest.raises(ValueError, match="same length"):
        cost(np.zeros((3, 96)), np.zeros((2, 12)))
    with pytest.raises(ValueError, match="action_weight"):
        VelocityCost(action_weight=-1.0)
    with pytest.raises(ValueError, match="heading"):
        VelocityCost(heading=(1.0, 1.0, 0.0))


# --- scenarios ---------------------------------------------------------------------------

TABLE_I = [
    "normal",
    "hilly",
    "uphill",
    "downhill",
    "gravity_10",
    "gravity_50",
    "gravity_200",
    "heavy",
    "end_cap_failure",
    "noise_0",
    "noise_20",
]


def test_presets_are_table_one_rows():
    assert list(PRESETS) == TABLE_I
    normal = PRESETS["normal"]
    assert (normal.terrain, normal.gravity_scale, normal.robot) == ("flat", 1.0, "normal")
    assert (normal.obs_noise, normal.obs_dropout, normal.failed_end_cap) == (0.1, 0.1, None)
    assert PRESETS["gravity_200"].gravity_scale == 2.0
    assert PRESETS["gravity_10"].gravity_scale == pytest.approx(0.1)
    assert PRESETS["heavy"].robot == "heavy"
    assert PRESETS["end_cap_failure"].failed_end_cap == 0
    assert (PRESETS["noise_20"].obs_noise, PRESETS["noise_20"].obs_dropout) == (0.2, 0.2)
    assert (PRESETS["noise_0"].obs_noise, PRESETS["noise_0"].obs_dropout) == (0.0, 0.0)
    # Every non-normal preset differs from normal.
    assert all(PRESETS[name] != normal for name in TABLE_I[1:])


def test_explicit_fields_override_preset():
    s = make_scenario("hilly", gravity_scale=0.5, obs_noise=0.0, robot=None)
    assert s == Scenario(terrain="hilly", gravity_scale=0.5, obs_noise=0.0)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: make_scenario("moon"), "'moon'.*normal, hilly"),
        (lambda: make_scenario("normal", wind=3), "wind"),
        (lambda: Scenario(terrain="icy"), "'icy'.*flat, hilly, uphill, downhill"),
        (lambda: Scenario(gravity_scale=0.0), "gravity_scale"),
        (lambda: Scenario(robot="light"), "'light'.*normal, heavy"),
        (lambda: Scenario(failed_end_cap=12), "failed_end_cap"),
        (lambda: Scenario(obs_dropout=1.0), "obs_dropout"),
        (lambda: Scenario(obs_noise=-0.1), "obs_noise"),
    ],
)
def test_bad_scenarios_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()
