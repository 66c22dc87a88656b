"""The compiled per-control-step path of SuperBall-v0 against its readable numpy references."""

import gymnasium
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import envs  # noqa: F401  (registers SuperBall-v0)
from envs.superball import NORMAL
from envs.superball import sensor_kernel as sk
from envs.superball.actions import action_to_motor_angles
from envs.superball.geometry import nominal_nodes
from envs.superball.sensors import (
    SensorNoise,
    end_cap_sensor_mask,
    full_observation,
    limited_observation,
    observation_bounds,
    periodic_sensor_mask,
)
from envs.superball.state import MOTOR_POS, NODE_POS, NODE_VEL, build_state

G = np.array([0.0, 0.0, -9.81 * 1.3])
PERIOD = 0.1


def _random_state(rng: np.random.Generator) -> np.ndarray:
    """A 96-D state of the nominal shape at a random attitude, with random velocities."""
    nodes = Rotation.random(random_state=rng.integers(2**31)).apply(
        nominal_nodes(NORMAL.rod_length)) + rng.normal(size=3)
    return build_state(nodes, rng.normal(scale=2.0, size=(12, 3)), rng.normal(size=12),
                       rng.normal(size=12))


def test_map_action_equals_clip_and_action_to_motor_angles():
    rng = np.random.default_rng(1)
    lo, hi = NORMAL.motor_min_angle, NORMAL.motor_max_angle
    for _ in range(200):
        a = rng.uniform(-2.0, 2.0, 12)
        clipped, theta = np.empty(12), np.empty(12)
        assert sk.map_action(a, lo, hi, clipped, theta) == -1
        np.testing.assert_array_equal(clipped, np.clip(a, -1.0, 1.0))
        np.testing.assert_allclose(theta, action_to_motor_angles(a, NORMAL), rtol=0, atol=1e-12)
    a[7], a[9] = np.nan, np.inf
    assert sk.map_action(a, lo, hi, clipped, theta) == 7


def test_all_finite():
    x = np.ones(96)
    assert sk.all_finite(x)
    for bad in (np.nan, np.inf, -np.inf):
        y = x.copy()
        y[50] = bad
        assert not sk.all_finite(y)


def test_full_observation_equals_reference_on_random_states():
    rng = np.random.default_rng(2)
    out = np.empty(36)
    for _ in range(200):
        x = _random_state(rng)
        sk.full_observation(x, out)
        ref = full_observation(x[MOTOR_POS], x[NODE_POS].reshape(12, 3),
                               x[NODE_VEL].reshape(12, 3))
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)


def test_limited_observation_equals_reference_on_random_states():
    rng = np.random.default_rng(3)
    out = np.empty(12)
    for _ in range(200):
        x = _random_state(rng)
        previous = rng.normal(scale=2.0, size=36)
        sk.limited_observation(x, previous, PERIOD, G, out)
        acc = (x[NODE_VEL] - previous).reshape(12, 3) / PERIOD
        ref = limited_observation(x[NODE_POS].reshape(12, 3), acc, G)
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", ["full", "limited", "state"])
@pytest.mark.parametrize(("noise", "dropout", "cap"), [(0.0, 0.0, None), (0.1, 0.3, 4),
                                                       (0.5, 0.0, 11), (0.0, 0.5, None)])
def test_sensor_noise_fast_equals_reference_draw_for_draw(mode, noise, dropout, cap):
    low, high = observation_bounds(mode, NORMAL)
    model = SensorNoise(low, high, noise=noise, dropout=dropout,
                        frozen=end_cap_sensor_mask(mode, cap), periodic=periodic_sensor_mask(mode))
    data, rng_ref, rng_fast = (np.random.default_rng(s) for s in (4, 5, 5))
    prev_ref = prev_fast = None
    for _ in range(100):
        # beyond the ranges too, so saturation and wrapping are exercised
        clean = low + (high - low) * data.uniform(-0.3, 1.3, low.shape)
        prev_ref, prev_fast = model(clean, prev_ref, rng_ref), model.fast(clean, prev_fast,
                                                                          rng_fast)
        np.testing.assert_allclose(prev_fast, prev_ref, rtol=0, atol=1e-12)
    assert rng_fast.bit_generator.state == rng_ref.bit_generator.state


def test_env_observation_is_the_reference_sensor_model_of_info_state():
    env = gymnasium.make("SuperBall-v0", obs_noise=0.0, obs_dropout=0.0)
    obs, info = env.reset(seed=0, options={"face": 2})
    rng = np.random.default_rng(6)
    for _ in range(20):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 12).astype(np.float32))
        x = info["state"]
        ref = full_observation(x[MOTOR_POS], x[NODE_POS].reshape(12, 3),
                               x[NODE_VEL].reshape(12, 3))
        low, high = observation_bounds("full", NORMAL)
        np.testing.assert_allclose(obs, np.clip(ref, low, high).astype(np.float32), rtol=0,
                                   atol=1e-6)
    env.close()
