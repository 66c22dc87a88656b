"""Sensor model of SUPERball: analytic checks of the pure sensor functions."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.superball import NORMAL
from envs.superball.geometry import RODS, nominal_nodes
from envs.superball.sensors import (
    FULL_DIM,
    FULL_ELEVATION,
    FULL_ELEVATION_RATE,
    FULL_MOTOR_POS,
    FULL_ROTATION,
    FULL_ROTATION_RATE,
    LIMITED_DIM,
    OBSERVATION_MODES,
    SensorNoise,
    accelerometers,
    end_cap_axes,
    end_cap_sensor_mask,
    full_observation,
    observation_bounds,
    periodic_sensor_mask,
    rod_angles,
    rod_axes,
)
from envs.superball.state import MOTOR_POS, MOTOR_VEL, STATE_DIM

G = np.array([0.0, 0.0, -9.81])


def _rotated_nodes(rotation: Rotation, offset=(0.3, -0.2, 1.0)) -> np.ndarray:
    return rotation.apply(nominal_nodes(NORMAL.rod_length)) + np.asarray(offset)


def _rod0_vertical() -> np.ndarray:
    """Nominal shape turned so that rod 0 points from end 0 straight up to end 1."""
    nodes = nominal_nodes(NORMAL.rod_length)
    axis = rod_axes(nodes)[0]
    rot, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [axis])
    return _rotated_nodes(rot)


def test_vertical_rod_at_rest_reads_plus_and_minus_one_g():
    nodes = _rod0_vertical()
    readings = accelerometers(nodes, np.zeros((12, 3)), G)
    top, bottom = RODS[0, 1], RODS[0, 0]
    assert readings[top] == pytest.approx(9.81, abs=1e-9)
    assert readings[bottom] == pytest.approx(-9.81, abs=1e-9)


def test_at_rest_reading_is_gravity_projected_on_outward_axis():
    nodes = _rotated_nodes(Rotation.from_rotvec([0.4, -1.1, 0.7]))
    readings = accelerometers(nodes, np.zeros((12, 3)), G)
    expected = 9.81 * end_cap_axes(nodes)[:, 2]
    np.testing.assert_allclose(readings, expected, atol=1e-12)
    # Two caps of one rod face opposite ways.
    np.testing.assert_allclose(readings[RODS[:, 0]], -readings[RODS[:, 1]], atol=1e-12)


def test_free_fall_reads_zero():
    nodes = _rotated_nodes(Rotation.from_rotvec([1.0, 0.2, -0.3]))
    readings = accelerometers(nodes, np.tile(G, (12, 1)), G)
    np.testing.assert_allclose(readings, 0.0, atol=1e-12)


def test_outward_axes_point_away_from_rod_centre():
    nodes = _rotated_nodes(Rotation.from_rotvec([0.2, 0.9, -0.5]))
    centres = nodes[RODS].mean(axis=1)  # (6, 3)
    rod_of_node = np.empty(12, dtype=int)
    rod_of_node[RODS.ravel()] = np.repeat(np.arange(6), 2)
    outward = nodes - centres[rod_of_node]
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    np.testing.assert_allclose(end_cap_axes(nodes), outward, atol=1e-12)


def test_rod_angles_of_known_directions():
    nodes = nominal_nodes(NORMAL.rod_length)
    elevations = np.array([0.0, 0.3, -0.6, 1.2, -1.4, 0.05])
    rotations = np.array([0.0, 2.5, -3.0, 1.0, -0.4, math.pi / 2])
    u = np.stack(
        [
            np.cos(elevations) * np.cos(rotations),
            np.cos(elevations) * np.sin(rotations),
            np.sin(elevations),
        ],
        axis=1,
    )
    nodes = nodes.copy()
    nodes[RODS[:, 1]] = nodes[RODS[:, 0]] + NORMAL.rod_length * u
    el, rot, _, _ = rod_angles(nodes, np.zeros((12, 3)))
    np.testing.assert_allclose(el, elevations, atol=1e-12)
    np.testing.assert_allclose(rot, rotations, atol=1e-12)


def test_spin_about_vertical_gives_rotation_rate_only():
    nodes = _rotated_nodes(Rotation.from_rotvec([0.3, 0.1, 0.2]))
    omega = np.array([0.0, 0.0, 0.8])
    com = nodes.mean(axis=0)
    vel = np.cross(omega, nodes - com) + np.array([0.5, 0.1, 0.0])  # plus a translation
    _, _, el_rate, rot_rate = rod_angles(nodes, vel)
    np.testing.assert_allclose(el_rate, 0.0, atol=1e-12)
    np.testing.assert_allclose(rot_rate, 0.8, atol=1e-12)


def test_angle_rates_match_finite_differences():
    rot0 = Rotation.from_rotvec([0.3, -0.7, 0.4])
    omega = np.array([0.9, -0.4, 0.3])
    dt = 1e-6
    nodes0 = _rotated_nodes(rot0)
    com = nodes0.mean(axis=0)
    vel = np.cross(omega, nodes0 - com)
    nodes1 = _rotated_nodes(Rotation.from_rotvec(omega * dt) * rot0)
    el0, rot0_, el_rate, rot_rate = rod_angles(nodes0, vel)
    el1, rot1_, _, _ = rod_angles(nodes1, vel)
    np.testing.assert_allclose((el1 - el0) / dt, el_rate, rtol=1e-4, atol=1e-5)
    dphi = np.angle(np.exp(1j * (rot1_ - rot0_)))
    np.testing.assert_allclose(dphi / dt, rot_rate, rtol=1e-4, atol=1e-5)


def test_full_observation_layout():
    nodes = _rotated_nodes(Rotation.from_rotvec([0.1, 0.2, 0.3]))
    vel = np.random.default_rng(0).normal(size=(12, 3))
    motors = np.linspace(8.0, 30.0, 12)
    obs = full_observation(motors, nodes, vel)
    assert obs.shape == (FULL_DIM,) == (36,)
    el, rot, el_rate, rot_rate = rod_angles(nodes, vel)
    np.testing.assert_array_equal(obs[FULL_MOTOR_POS], motors)
    np.testing.assert_array_equal(obs[FULL_ELEVATION], el)
    np.testing.assert_array_equal(obs[FULL_ROTATION], rot)
    np.testing.assert_array_equal(obs[FULL_ELEVATION_RATE], el_rate)
    np.testing.assert_array_equal(obs[FULL_ROTATION_RATE], rot_rate)


def test_sensors_broadcast_over_robots():
    rng = np.random.default_rng(11)
    nodes = np.stack([_rotated_nodes(Rotation.random(random_state=k)) for k in range(4)])
    vel, acc = rng.normal(size=(4, 12, 3)), rng.normal(size=(4, 12, 3))
    motors = rng.uniform(8, 40, size=(4, 12))
    batched_full = full_observation(motors, nodes, vel)
    batched_acc = accelerometers(nodes, acc, G)
    assert batched_full.shape == (4, FULL_DIM) and batched_acc.shape == (4, 12)
    for k in range(4):
        np.testing.assert_allclose(batched_full[k], full_observation(motors[k], nodes[k], vel[k]))
        np.testing.assert_allclose(batched_acc[k], accelerometers(nodes[k], acc[k], G))


@pytest.mark.parametrize("mode,dim", [("full", 36), ("limited", 12), ("state", 96)])
def test_bounds_shapes_and_order(mode, dim):
    low, high = observation_bounds(mode, NORMAL)
    assert low.shape == high.shape == (dim,)
    assert np.all(low < high) and np.all(np.isfinite(low)) and np.all(np.isfinite(high))


def test_bounds_cover_one_g_at_double_gravity():
    low, high = observation_bounds("limited", NORMAL)
    assert np.all(high > 2 * 9.81) and np.all(low < -2 * 9.81)


def test_unknown_mode_is_named():
    with pytest.raises(ValueError, match="'partial'.*full, limited, state"):
        observation_bounds("partial", NORMAL)


def test_end_cap_masks():
    assert np.flatnonzero(end_cap_sensor_mask("limited", 7)).tolist() == [7]
    assert np.flatnonzero(end_cap_sensor_mask("full", 3)).tolist() == [FULL_MOTOR_POS.start + 3]
    state_mask = end_cap_sensor_mask("state", 5)
    assert np.flatnonzero(state_mask).tolist() == [MOTOR_POS.start + 5, MOTOR_VEL.start + 5]
    assert state_mask.shape == (STATE_DIM,)
    for mode in OBSERVATION_MODES:
        assert not end_cap_sensor_mask(mode, None).any()
    with pytest.raises(ValueError, match="12"):
        end_cap_sensor_mask("limited", 12)


# --- noise, dropout and failed sensors ---------------------------------------------------


def _wide_noise(noise=0.0, dropout=0.0, frozen=None):
    low, high = np.full(LIMITED_DIM, -100.0), np.full(LIMITED_DIM, 100.0)
    return SensorNoise(low, high, noise=noise, dropout=dropout, frozen=frozen)


def test_noise_std_is_fraction_of_range():
    model = _wide_noise(noise=0.1)
    rng = np.random.default_rng(1)
    clean = np.linspace(-5.0, 5.0, LIMITED_DIM)
    samples = np.stack([model(clean, None, rng) for _ in range(4000)])
    err = samples - clean
    # std 0.1 * 200 = 20 per sensor; 4000 samples give ~1.1 % relative error of the std.
    np.testing.assert_allclose(err.std(axis=0), 20.0, rtol=0.05)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=4 * 20.0 / math.sqrt(4000))


def test_noisy_readings_saturate_at_range():
    low, high = np.full(3, -1.0), np.full(3, 1.0)
    model = SensorNoise(low, high, noise=2.0)
    rng = np.random.default_rng(2)
    samples = np.stack([model(np.zeros(3), None, rng) for _ in range(200)])
    assert samples.min() == -1.0 and samples.max() == 1.0


def test_headings_wrap_instead_of_saturating():
    low, high = np.array([-math.pi, -1.0]), np.array([math.pi, 1.0])
    model = SensorNoise(low, high, noise=0.05, periodic=np.array([True, False]))
    rng = np.random.default_rng(6)
    clean = np.array([math.pi - 0.01, 0.0])
    samples = np.stack([model(clean, None, rng) for _ in range(2000)])
    assert np.all((samples[:, 0] >= -math.pi) & (samples[:, 0] < math.pi))
    # About half the noisy headings cross +pi and reappear just above -pi; none stick at pi.
    assert 0.4 < np.mean(samples[:, 0] < 0.0) < 0.6
    assert np.mean(samples[:, 0] == math.pi) == 0.0
    # The circular error keeps the full noise level: std 0.05 * 2 pi.
    err = np.angle(np.exp(1j * (samples[:, 0] - clean[0])))
    assert err.std() == pytest.approx(0.05 * 2 * math.pi, rel=0.08)
    assert periodic_sensor_mask("full")[FULL_ROTATION].all()
    assert periodic_sensor_mask("full").sum() == 6
    assert not periodic_sensor_mask("limited").any() and not periodic_sensor_mask("state").any()


def test_dropout_rate_matches_setting():
    model = _wide_noise(dropout=0.1)
    rng = np.random.default_rng(3)
    prev = model(np.zeros(LIMITED_DIM), None, rng)
    n, dropped = 10000, 0
    for t in range(1, n + 1):
        obs = model(np.full(LIMITED_DIM, float(t % 50)), prev, rng)  # changes every step
        dropped += bool(np.array_equal(obs, prev))
        prev = obs
    # Binomial(10000, 0.1): std 30; allow 4 std.
    assert abs(dropped - 1000) < 120


def test_first_observation_is_never_dropped():
    model = _wide_noise(dropout=0.99)
    rng = np.random.default_rng(4)
    clean = np.arange(LIMITED_DIM, dtype=float)
    for _ in range(50):
        np.testing.assert_array_equal(model(clean, None, rng), clean)


def test_frozen_sensor_keeps_first_reading():
    frozen = np.zeros(LIMITED_DIM, dtype=bool)
    frozen[4] = True
    model = _wide_noise(frozen=frozen)
    rng = np.random.default_rng(5)
    obs = model(np.zeros(LIMITED_DIM), None, rng)
    for t in range(1, 20):
        obs = model(np.full(LIMITED_DIM, float(t)), obs, rng)
        assert obs[4] == 0.0
        np.testing.assert_array_equal(np.delete(obs, 4), float(t))


def test_noise_is_reproducible_from_the_generator():
    model = _wide_noise(noise=0.2, dropout=0.3)

    def run(seed):
        rng = np.random.default_rng(seed)
        prev, out = None, []
        for t in range(30):
            prev = model(np.full(LIMITED_DIM, float(t)), prev, rng)
            out.append(prev)
        return np.stack(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"noise": -0.1}, "obs_noise"),
        ({"noise": float("nan")}, "obs_noise"),
        ({"dropout": 1.0}, "obs_dropout"),
        ({"dropout": -0.5}, "obs_dropout"),
        ({"frozen": np.zeros(3, dtype=bool)}, "frozen"),
    ],
)
def test_bad_noise_settings_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _wide_noise(**kwargs)


def test_noise_spans_follow_the_papers_code():
    """10 % noise is 2.0 m/s^2 on an accelerometer (the paper's code: 0.1 x 20 m/s^2, +-1 g),
    not 10 % of its +-4 g full scale, and 10 % of the stroke on a motor position."""
    from envs.superball.sensors import ACCEL_RANGE, noise_spans

    limited = noise_spans("limited", NORMAL)
    np.testing.assert_allclose(0.1 * limited, 2.0)
    np.testing.assert_allclose(noise_spans("limited", NORMAL, "full_scale"), 2 * ACCEL_RANGE)
    full = noise_spans("full", NORMAL)
    np.testing.assert_allclose(full[:12], NORMAL.motor_max_angle - NORMAL.motor_min_angle)
    assert (full > 0).all() and noise_spans("state", NORMAL).shape == (96,)
    with pytest.raises(ValueError, match="noise_reference"):
        noise_spans("limited", NORMAL, "sensor")


@pytest.mark.parametrize(("reference", "expected"), [("nominal", 2.0), ("full_scale", 7.85)])
def test_a_resting_robots_accelerometers_carry_the_configured_noise(reference, expected):
    """At rest the clean readings are constant, so what varies is the noise: its standard
    deviation at obs_noise 0.1 is 2.0 m/s^2 (nominal) or 7.85 m/s^2 (full scale)."""
    import gymnasium as gym

    env = gym.make("SuperBall-v0", observation_mode="limited", obs_noise=0.1, obs_dropout=0.0,
                   noise_reference=reference, safe_actions=False)
    env.reset(seed=3, options={"face": 0})
    hold = -np.ones(12, dtype=np.float32)
    for _ in range(20):  # settle under the held command
        env.step(hold)
    obs = np.array([env.step(hold)[0] for _ in range(150)])
    env.close()
    std = (obs - obs.mean(axis=0)).std()
    assert std == pytest.approx(expected, rel=0.1)
