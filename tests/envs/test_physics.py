"""Physics of the SUPERball robot and world: cable law, stability, accuracy, invariants."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from envs.superball import geometry as g
from envs.superball import kernel
from envs.superball.cables import CableNetwork, cable_tension, motor_step, rod_inertia
from envs.superball.env import CONTROL_DT
from envs.superball.params import HEAVY, NORMAL
from envs.superball.robot import SuperBallRobot, rod_collision_shape, settled_configuration
from envs.superball.state import STATE_DIM, build_state
from envs.superball.world import DEFAULT_PHYSICS_DT, TERRAINS, World

#: The reference's flop trial: NTRT's motor range, every motor starting at 0 rad (0.95 m).
FULL_RANGE = NORMAL.replace(motor_min_angle=0.0, initial_motor_angle=0.0)
PULL = 40.0  # rad, the agent clamp's most contracted setting


def _stiffness(params=NORMAL) -> np.ndarray:
    return np.repeat([params.actuated_stiffness, params.passive_stiffness], 12)


def _inertia_t(params=NORMAL) -> float:
    return params.rod_mass * (3 * params.rod_radius**2 + params.rod_length**2) / 12


def _kinetic_energy(robot: SuperBallRobot) -> float:
    """Translational + rotational energy (J) of the six rods (solid cylinders)."""
    p = robot.params
    lin, ang = robot.rod_velocities()
    nodes = robot.node_positions()
    axes = nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    spin = (ang * axes).sum(axis=1)
    transverse = (ang**2).sum(axis=1) - spin**2
    return float(0.5 * p.rod_mass * (lin**2).sum() + 0.5 * _inertia_t(p) * transverse.sum()
                 + 0.25 * p.rod_mass * p.rod_radius**2 * (spin**2).sum())


def _ground_face(robot: SuperBallRobot) -> int | None:
    low = set(np.argsort(robot.node_positions()[:, 2])[:3].tolist())
    return next((i for i, (nodes, _) in enumerate(g.RING_FACES) if set(nodes) == low), None)


def _flop(world: World, robot: SuperBallRobot, face: int, pull_s=2.5, relax_s=1.5) -> None:
    """Pull ring face ``face``'s actuated cable to PULL, then relax it (others at 0)."""
    theta = np.zeros(12)
    theta[g.RING_FACES[face][1]] = PULL
    robot.set_motor_targets(theta)
    world.step_for(pull_s)
    robot.set_motor_targets(np.zeros(12))
    world.step_for(relax_s)


# ---------------------------------------------------------------------- the cable law
def test_cable_law_analytic():
    k, c = np.full(5, 1000.0), np.full(5, 200.0)
    rest = np.full(5, 1.0)
    length = np.array([0.9, 1.1, 1.1, 1.1, 1.1])
    rate = np.array([5.0, 0.0, 0.2, 10.0, -10.0])
    t = cable_tension(length, rate, rest, k, c)
    # slack -> 0 whatever the rate; 100 N spring; +40 N damping; damping clipped to +-100 N
    np.testing.assert_allclose(t, [0.0, 100.0, 140.0, 200.0, 0.0])


def test_cable_law_never_negative():
    rng = np.random.default_rng(0)
    length = rng.uniform(0.5, 1.5, 10_000)
    rate = rng.normal(0.0, 5.0, 10_000)
    t = cable_tension(length, rate, np.ones(10_000), np.full(10_000, 3000.0),
                      np.full(10_000, 200.0))
    assert (t >= 0).all() and (t[length <= 1.0] == 0).all()
    assert (t <= 2 * 3000.0 * np.maximum(length - 1.0, 0) + 1e-9).all()


def _anchor_lengths(centres: np.ndarray, quats: np.ndarray, params=NORMAL) -> np.ndarray:
    """Cable lengths (24,) between the surface anchors of rods at these poses, written out
    from the anchors' body-frame offsets (independently of CableNetwork)."""
    offsets = g.anchor_offsets(params.rod_length, params.rod_radius)
    node_rod, _ = g.node_to_rod()
    end_rod = node_rod[g.CABLES]
    ends = [centres[end_rod[:, k]] + Rotation.from_quat(quats[end_rod[:, k]]).apply(offsets[:, k])
            for k in range(2)]
    return np.linalg.norm(ends[1] - ends[0], axis=1)


def _rod_jacobian_fd(robot: SuperBallRobot) -> np.ndarray:
    """dL/d(twist) (24, 36) by central differences of the anchor-to-anchor cable lengths:
    per rod a translation (3) and a rotation about the world axes (3)."""
    centres, quats = robot.rod_poses()
    eps, jac = 1e-6, np.zeros((24, 36))
    for r in range(6):
        for j in range(6):
            cols = []
            for s in (1.0, -1.0):
                p, q = centres.copy(), quats.copy()
                if j < 3:
                    p[r, j] += s * eps
                else:
                    q[r] = (Rotation.from_rotvec(s * eps * np.eye(3)[j - 3])
                            * Rotation.from_quat(q[r])).as_quat()
                cols.append(_anchor_lengths(p, q, robot.params))
            jac[:, 6 * r + j] = (cols[0] - cols[1]) / (2 * eps)
    return jac


def _mass_matrix(robot: SuperBallRobot) -> np.ndarray:
    """The rods' mass matrix (36, 36): mass, and the solid cylinder's world-frame inertia."""
    p = robot.params
    inertia_t, inertia_a = rod_inertia(p)
    _, quats = robot.rod_poses()
    m = np.zeros((36, 36))
    for r, rot in enumerate(Rotation.from_quat(quats).as_matrix()):
        m[6 * r : 6 * r + 3, 6 * r : 6 * r + 3] = p.rod_mass * np.eye(3)
        m[6 * r + 3 : 6 * r + 6, 6 * r + 3 : 6 * r + 6] = (
            rot @ np.diag([inertia_t, inertia_t, inertia_a]) @ rot.T)
    return m


def _moving_robot_rows() -> tuple[SuperBallRobot, np.ndarray, np.ndarray]:
    """A robot in mid-motion, its rod rows (6, 13) and rest lengths (24,) that leave three
    of its cables slack."""
    world = World()
    robot = SuperBallRobot(world)
    robot.place_on_face(0)
    robot.set_motor_targets(np.linspace(NORMAL.motor_min_angle, NORMAL.motor_max_angle, 12))
    world.step_for(0.6)
    rest = robot.rest_lengths
    rest[[2, 9, 17]] = robot.cable_lengths()[[2, 9, 17]] + 0.01
    (centres, quats), (lin, ang) = robot.rod_poses(), robot.rod_velocities()
    return robot, np.concatenate([centres, lin, quats, ang], axis=1), rest


def _rod_axes_and_spin(nodes: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each rod's unit axis (6, 3), from its end nodes, and its spin w . a about it (6,)."""
    axes = (nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]]) / NORMAL.rod_length
    return axes, (rows[:, 10:13] * axes).sum(axis=1)


SPIN_DAMPED = NORMAL.replace(rod_spin_damping=1.6e-3)


def test_anchors_sit_on_the_rod_surface_towards_the_other_end():
    """NTRT's connection point: the end node plus one rod radius, perpendicular to the rod,
    towards the cable's other node; so every nominal cable is shorter than axis to axis."""
    p = NORMAL
    nodes = g.nominal_nodes(p.rod_length)
    anchors = g.anchor_points(p.rod_length, p.rod_radius)
    node_rod, _ = g.node_to_rod()
    axes = nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for k in range(2):
        here, there = g.CABLES[:, k], g.CABLES[:, 1 - k]
        off = anchors[:, k] - nodes[here]
        np.testing.assert_allclose(np.linalg.norm(off, axis=1), p.rod_radius, rtol=1e-12)
        np.testing.assert_allclose((off * axes[node_rod[here]]).sum(axis=1), 0.0, atol=1e-12)
        assert ((off * (nodes[there] - nodes[here])).sum(axis=1) > 0).all()
    axis_length = p.rod_length * np.sqrt(6) / 4
    np.testing.assert_allclose(g.nominal_anchor_lengths(p.rod_length, p.rod_radius), 1.01362,
                               atol=1e-5)
    assert axis_length - 1.01362 > 0.05
    # NTRT's passive pretension of 10 N makes the passive rest length 1.0036 m
    assert p.passive_rest_length == pytest.approx(1.0036, abs=1e-4)


def test_wrenches_equal_the_48_anchor_forces():
    robot, rows, rest = _moving_robot_rows()
    net = CableNetwork(SPIN_DAMPED)
    tension, wrench = net.wrenches(rows, rest, DEFAULT_PHYSICS_DT)
    centres, quats = rows[:, :3], rows[:, 6:10]
    offsets = g.anchor_offsets(NORMAL.rod_length, NORMAL.rod_radius)
    force, torque = np.zeros((6, 3)), np.zeros((6, 3))
    node_rod, _ = g.node_to_rod()
    for c, (a, b) in enumerate(g.CABLES):
        ra, rb = node_rod[a], node_rod[b]
        oa = Rotation.from_quat(quats[ra]).apply(offsets[c, 0])
        ob = Rotation.from_quat(quats[rb]).apply(offsets[c, 1])
        d = centres[rb] + ob - centres[ra] - oa
        n = d / np.linalg.norm(d)
        for r, o, f in ((ra, oa, tension[c] * n), (rb, ob, -tension[c] * n)):
            force[r] += f
            torque[r] += np.cross(o, f)
    # plus the spin damping about each rod's own axis a
    axes, spin = _rod_axes_and_spin(robot.node_positions(), rows)
    torque -= SPIN_DAMPED.rod_spin_damping * spin[:, None] * axes
    np.testing.assert_allclose(wrench[:6], force, atol=1e-9)
    np.testing.assert_allclose(wrench[6:12], torque, atol=1e-9)
    np.testing.assert_array_equal(wrench[12:], centres)
    assert (tension[[2, 9, 17]] == 0).all() and (np.delete(tension, [2, 9, 17]) > 0).all()
    # the anchors' levers twist the rods about their own axes
    assert np.abs((torque * axes).sum(axis=1)).max() > 1.0
    robot.world.close()


def test_spin_damping_only_resists_spin_about_the_rod_axis():
    """With every cable slack the wrench is the spin damping alone: a torque along each rod's
    axis, -c (w . a) a, that takes energy out of the spin and leaves tumbling alone."""
    robot, rows, _ = _moving_robot_rows()
    net = CableNetwork(SPIN_DAMPED)
    slack = robot.cable_lengths() + 1.0
    rng = np.random.default_rng(0)
    rows[:, 10:13] = rng.normal(scale=20.0, size=(6, 3))  # rad/s, spin and tumbling
    tension, wrench = net.wrenches(rows, slack, DEFAULT_PHYSICS_DT)
    assert (tension == 0).all()
    np.testing.assert_array_equal(wrench[:6], 0.0)
    axes, spin = _rod_axes_and_spin(robot.node_positions(), rows)
    torque = wrench[6:12]
    np.testing.assert_allclose(np.cross(torque, axes), 0.0, atol=1e-12)  # along the axis
    np.testing.assert_allclose((torque * axes).sum(axis=1), -SPIN_DAMPED.rod_spin_damping * spin)
    assert ((torque * rows[:, 10:13]).sum(axis=1) <= 0.0).all()  # power: never feeds it
    robot.world.close()


def test_implicit_damping_solves_the_backward_euler_equation():
    """Against a dense reference: J from finite differences of the anchor-to-anchor cable
    lengths, M the rods' mass and full inertia, (1/c + dt J M^-1 J^T) T_d = dL/dt over the
    taut cables, then clipped."""
    robot, rows, rest = _moving_robot_rows()
    net = CableNetwork(NORMAL)
    dt = DEFAULT_PHYSICS_DT
    _, length, rate = net.cables(rows)
    got = net.step_tensions(rows, rest, dt)

    jac = _rod_jacobian_fd(robot)
    np.testing.assert_allclose(jac, net.jacobian(rows), atol=1e-6)
    taut = length > rest
    a_mat = jac[taut] @ np.linalg.solve(_mass_matrix(robot), jac[taut].T)
    damp = np.zeros(24)
    damp[taut] = np.linalg.solve(np.eye(taut.sum()) / NORMAL.cable_damping + dt * a_mat,
                                 rate[taut])
    spring = _stiffness() * np.maximum(length - rest, 0)
    np.testing.assert_allclose(got, spring + np.clip(damp, -spring, spring), atol=1e-5)
    # as dt -> 0 the step's tension is the cable law at the current rates
    tiny = net.step_tensions(rows, rest, 1e-12)
    np.testing.assert_allclose(tiny, cable_tension(length, rate, rest, _stiffness(),
                                                   np.full(24, NORMAL.cable_damping)),
                               atol=1e-6)
    robot.world.close()


def test_default_step_is_within_spring_stability_limit():
    """Explicit springs (symplectic Euler) need omega_max dt < 2; keep a 1.5x margin.  The
    stiffness matrix J^T K J comes from finite differences of the cable lengths; the mass
    matrix has the rods' small axial inertia, so the stiffest mode is a rod's spin."""
    world = World()
    robot = SuperBallRobot(world)
    for theta in (NORMAL.motor_min_angle, 25.0):
        robot.place_on_face(0, motor_angles=np.full(12, theta))
        jac = _rod_jacobian_fd(robot)
        taut = robot.cable_lengths() > robot.rest_lengths
        stiff = jac.T @ np.diag(_stiffness() * taut) @ jac
        m_half = np.linalg.cholesky(_mass_matrix(robot))
        scaled = np.linalg.solve(m_half, np.linalg.solve(m_half, stiff).T)
        omega = np.sqrt(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).max())
        assert 80.0 < omega
        assert omega * DEFAULT_PHYSICS_DT < 2.0 / 1.5
    world.close()


# ---------------------------------------------------------------------- the compiled kernel
def _random_rows(rng: np.random.Generator, params=NORMAL) -> np.ndarray:
    """Rod rows (6, 13) of a random near-icosahedral pose in random motion."""
    nodes = g.nominal_nodes(params.rod_length) * rng.uniform(0.8, 1.0)
    centres, quats = SuperBallRobot._poses_from_nodes(nodes + rng.normal(0.0, 0.05, (12, 3)))
    return np.concatenate([centres, rng.normal(0.0, 1.0, (6, 3)), quats,
                           rng.normal(0.0, 2.0, (6, 3))], axis=1)


@pytest.mark.parametrize("params", [NORMAL, HEAVY, NORMAL.replace(cable_damping=0.0)],
                         ids=["normal", "heavy", "undamped"])
def test_kernel_equals_the_numpy_cable_network(params):
    """The compiled step reproduces CableNetwork.wrenches (the readable reference) to
    round-off on random states, slack cables included, and records tensions and their max."""
    rng = np.random.default_rng(7)
    net = CableNetwork(params)
    consts = kernel.KernelConstants.build(net, params).buffer
    slack_seen = 0
    for _ in range(50):
        rows = _random_rows(rng, params)
        rest = np.concatenate([rng.uniform(params.min_rest_length, params.max_rest_length, 12),
                               np.full(12, params.passive_rest_length)])
        dt = rng.uniform(1e-3, 0.015)
        motors = np.zeros(kernel.MOTOR_BUFFER)
        motors[kernel.REST], motors[kernel.MAX_TENSION] = rest, 50.0
        motors[kernel.TARGET] = rest[:12]
        out = np.empty(54)
        assert kernel.physics_step(rows.ravel(), motors, consts, dt, out) == 0
        # the cap pays out over-stretched cables before the tensions: compare on the result
        _, length, _ = net.cables(rows)
        rest_after, _ = motor_step(rest[:12], rest[:12], length[:12], params.actuated_stiffness,
                                   params.cable_speed, params.tension_cap,
                                   params.spool_length_per_rad, dt)
        np.testing.assert_array_equal(motors[kernel.REST][:12], rest_after)
        rest = np.concatenate([rest_after, rest[12:]])
        tension, wrench = net.wrenches(rows, rest, dt)
        np.testing.assert_allclose(motors[kernel.TENSION], tension, rtol=0,
                                   atol=1e-12 * np.abs(tension).max())
        np.testing.assert_allclose(out.reshape(18, 3), wrench, rtol=0,
                                   atol=1e-12 * np.abs(wrench).max())
        assert motors[kernel.MAX_TENSION] == max(50.0, motors[kernel.TENSION].max())
        slack_seen += int((tension == 0).sum())
    assert slack_seen > 0  # the random states did exercise slack cables


def test_kernel_motor_update_equals_the_numpy_motor_law():
    """Bit-for-bit the reference motor law, including the tension cap, and idle detection."""
    rng = np.random.default_rng(3)
    p = NORMAL
    consts = kernel.KernelConstants.build(CableNetwork(p), p).buffer
    for _ in range(20):
        motors = np.zeros(kernel.MOTOR_BUFFER)
        motors[kernel.REST] = rng.uniform(0.6, 0.95, 24)
        motors[kernel.TARGET] = np.where(rng.random(12) < 0.3, motors[:12],
                                         rng.uniform(0.6, 0.95, 12))
        length = motors[kernel.REST] + rng.uniform(0.0, 0.3, 24)  # some past the cap
        before = motors.copy()
        rest, vel = motor_step(before[:12], before[kernel.TARGET], length[:12],
                               p.actuated_stiffness, p.cable_speed, p.tension_cap,
                               p.spool_length_per_rad, 0.01)
        kernel.motor_update(motors, length, consts, 0.01)
        np.testing.assert_array_equal(motors[:12], rest)
        np.testing.assert_array_equal(motors[kernel.MOTOR_VEL], vel)
        np.testing.assert_array_equal(motors[12:24], before[12:24])  # passive cables fixed
        np.testing.assert_array_equal(motors[kernel.TARGET], before[kernel.TARGET])  # kept
        idle = (vel == 0).all() and (rest == before[kernel.TARGET]).all()
        assert motors[kernel.IDLE] == float(idle)
    motors[kernel.TARGET] = motors[:12]  # at target: the next update marks the motors idle
    kernel.motor_update(motors, motors[kernel.REST].copy(), consts, 0.01)
    assert motors[kernel.IDLE] == 1.0 and (motors[kernel.MOTOR_VEL] == 0).all()


def test_kernel_targets_equal_the_numpy_mapping():
    consts = kernel.KernelConstants.build(CableNetwork(NORMAL), NORMAL).buffer
    motors = np.zeros(kernel.MOTOR_BUFFER)
    motors[kernel.IDLE] = 1.0
    theta = np.random.default_rng(2).uniform(-10.0, 60.0, 12)  # beyond both command limits
    assert kernel.set_targets(theta, motors, consts)
    clipped = np.clip(theta, NORMAL.motor_min_angle, NORMAL.motor_max_angle)
    np.testing.assert_array_equal(motors[kernel.TARGET], NORMAL.angle_to_rest_length(clipped))
    assert motors[kernel.IDLE] == 0.0
    before = motors.copy()
    theta[4] = np.inf
    assert not kernel.set_targets(theta, motors, consts)
    np.testing.assert_array_equal(motors, before)  # a rejected command changes nothing


def test_kernel_cholesky_matches_numpy_and_reports_indefinite():
    rng = np.random.default_rng(5)
    m = rng.normal(size=(24, 24))
    a = m @ m.T + 24 * np.eye(24)
    b = rng.normal(size=24)
    x, factor = b.copy(), a.copy()
    assert kernel.cholesky_solve(factor, x) == 0
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-12)
    np.testing.assert_allclose(np.tril(factor), np.linalg.cholesky(a), rtol=1e-12, atol=1e-14)
    a[3, 3] = -1.0  # first non-positive pivot at order 4, as LAPACK's info
    assert kernel.cholesky_solve(a.copy(), b.copy()) == 4


def test_kernel_nodes_and_state_equal_the_numpy_ones():
    rng = np.random.default_rng(11)
    net = CableNetwork(NORMAL)
    consts = kernel.KernelConstants.build(net, NORMAL).buffer
    rows = _random_rows(rng)
    out = np.empty((12, 6))
    kernel.node_states(rows.ravel(), consts, out)
    nodes = net.nodes(rows)
    np.testing.assert_allclose(out, nodes, rtol=0, atol=1e-14)
    motors = np.zeros(kernel.MOTOR_BUFFER)
    motors[kernel.REST] = rng.uniform(0.6, 0.95, 24)
    motors[kernel.MOTOR_VEL] = rng.normal(0.0, 5.0, 12)
    x = np.empty(STATE_DIM)
    kernel.state_vector(rows.ravel(), motors, consts, x)
    ref = build_state(nodes[:, :3], nodes[:, 3:], NORMAL.rest_length_to_angle(motors[:12]),
                      motors[kernel.MOTOR_VEL])
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(kernel.centre_of_mass(rows.ravel()), rows[:, :3].mean(axis=0),
                               rtol=0, atol=1e-15)


# ---------------------------------------------------------------------- cables on the robot
def test_cables_never_push_and_are_zero_when_slack():
    world = World(gravity_scale=0.0)
    # rest lengths (1.5 m) longer than every nominal cable (1.01 m): all slack
    robot = SuperBallRobot(world, NORMAL.replace(passive_pretension=-500.0, spool_rest_length=1.5))
    robot.set_node_configuration(g.nominal_nodes(NORMAL.rod_length) + [0, 0, 3.0])
    np.testing.assert_array_equal(robot.cable_tensions(), 0.0)
    world.step_for(0.5)
    np.testing.assert_array_equal(robot.applied_tensions, 0.0)
    lin, ang = robot.rod_velocities()
    np.testing.assert_array_equal(lin, 0.0)  # slack cables exert nothing
    np.testing.assert_array_equal(ang, 0.0)
    # a random motor sequence from rest on a face: every applied tension >= 0, 0 if slack
    world2 = World()
    robot2 = SuperBallRobot(world2)
    robot2.place_on_face(1)
    rng = np.random.default_rng(1)
    for _ in range(30):
        robot2.set_motor_targets(rng.uniform(NORMAL.motor_min_angle, NORMAL.motor_max_angle, 12))
        for _ in range(10):
            slack = robot2.cable_lengths() <= robot2.rest_lengths
            world2.step()
            assert (robot2.applied_tensions >= 0).all()
            assert (robot2.applied_tensions[slack] == 0).all()
        assert (robot2.cable_tensions() >= 0).all()
    world.close()
    world2.close()


def test_cable_forces_conserve_momentum_in_free_fall():
    """Cables are internal forces: with no gravity and no contact, a robot starting at rest
    keeps zero linear and angular momentum whatever the motors do."""
    world = World(gravity_scale=0.0)
    robot = SuperBallRobot(world)
    robot.set_node_configuration(g.nominal_nodes(NORMAL.rod_length) + [0, 0, 5.0])
    rng = np.random.default_rng(2)
    m, it, ia = NORMAL.rod_mass, _inertia_t(), 0.5 * NORMAL.rod_mass * NORMAL.rod_radius**2
    for _ in range(10):
        robot.set_motor_targets(rng.uniform(NORMAL.motor_min_angle, NORMAL.motor_max_angle, 12))
        world.step_for(0.1)
        centres, quats = robot.rod_poses()
        lin, ang = robot.rod_velocities()
        momentum = m * lin.sum(axis=0)
        spin = np.zeros(3)
        for p, q, v, w in zip(centres, quats, lin, ang, strict=True):
            rot = np.reshape(pb.getMatrixFromQuaternion(q.tolist()), (3, 3))
            spin += m * np.cross(p, v) + rot @ np.diag([it, it, ia]) @ rot.T @ w
        assert np.abs(momentum).max() < 1e-9 * m
        # Bullet's explicit rotation update of a rod spinning about its small axial inertia
        # does not keep angular momentum exactly: a 3.4e-3 kg m^2/s drift in 1 s (the rods'
        # transverse inertia is 0.65 kg m^2)
        assert np.abs(spin).max() < 1e-2
    assert robot.max_tension_since_reset > 50.0  # the cables did pull
    world.close()


# ---------------------------------------------------------------------- motors
def test_motor_tracks_target_at_cable_speed():
    world = World(gravity_scale=0.0)
    robot = SuperBallRobot(world, FULL_RANGE)
    robot.set_node_configuration(g.nominal_nodes(NORMAL.rod_length) + [0, 0, 5.0])
    robot.reset_motors(np.zeros(12))
    theta = np.zeros(12)
    theta[3] = PULL
    robot.set_motor_targets(theta)
    world.step_for(1.0)
    speed = NORMAL.cable_speed / NORMAL.spool_length_per_rad  # rad/s
    assert robot.motor_angles[3] == pytest.approx(speed * 1.0, rel=1e-9)
    assert robot.motor_velocities[3] == pytest.approx(speed, rel=1e-9)
    np.testing.assert_array_equal(robot.motor_angles[np.arange(12) != 3], 0.0)
    world.step_for(1.0)  # 40 rad takes 1.8 s: reached and held
    assert robot.motor_angles[3] == pytest.approx(PULL)
    assert robot.motor_velocities[3] == 0.0
    assert robot.rest_lengths[3] == pytest.approx(NORMAL.angle_to_rest_length(PULL))
    np.testing.assert_array_equal(robot.rest_lengths[12:], NORMAL.passive_rest_length)
    world.close()


def test_heavy_motors_are_slower():
    world = World(gravity_scale=0.0)
    robot = SuperBallRobot(world, HEAVY)
    robot.set_node_configuration(g.nominal_nodes(NORMAL.rod_length) + [0, 0, 5.0])
    robot.reset_motors(np.zeros(12))  # nominal shape: every tension below the cap
    theta = np.zeros(12)
    theta[5] = 30.0
    robot.set_motor_targets(theta)
    world.step_for(0.5)
    assert robot.motor_angles[5] == pytest.approx(0.5 * HEAVY.motor_speed)
    assert HEAVY.motor_speed == pytest.approx(0.5 * NORMAL.motor_speed)
    world.close()


def test_tension_cap_holds_the_pull_near_the_cap():
    """NTRT's cap: a target the cable could not reach under the cap is lowered to it, so a
    motor pulling against the structure stalls with its cable at about the cap."""
    cap = 150.0
    world = World()
    robot = SuperBallRobot(world, FULL_RANGE.replace(tension_cap=cap))
    robot.place_on_face(0)
    motor = 0
    theta = np.zeros(12)
    theta[motor] = PULL
    robot.set_motor_targets(theta)
    world.step_for(3.0)
    stalled = robot.motor_angles[motor]
    assert 0.0 < stalled < PULL - 1.0  # stopped short of the target
    assert robot.cable_tensions()[motor] == pytest.approx(cap, rel=0.15)
    theta[motor] = 0.0
    robot.set_motor_targets(theta)
    world.step_for(0.2)
    assert robot.motor_angles[motor] < stalled  # paying out is always allowed
    world.close()


def test_an_over_tensioned_cable_pays_out():
    """The motor law lowers the target of a cable stretched past the cap, k (L - target) >
    cap, to L - cap / k: the rest length grows (pays out) even against a shorter command."""
    k, cap, speed, dt = 3000.0, 400.0, 0.2, 0.01
    rest, target = np.array([0.70, 0.70]), np.array([0.60, 0.60])
    length = np.array([0.90, 0.95])  # spring tensions at the target: 900 N and 1,050 N
    new_rest, vel = motor_step(rest, target, length, k, speed, cap, 0.009, dt)
    np.testing.assert_allclose(new_rest, rest + speed * dt)  # both pay out at full speed
    assert (vel < 0).all()
    new_rest, _ = motor_step(rest, target, np.array([0.70, 0.72]), k, speed, cap, 0.009, dt)
    np.testing.assert_allclose(new_rest, rest - speed * dt)  # under the cap: reel in


# ---------------------------------------------------------------------- rest and stability
@pytest.mark.parametrize("face", [0, 3])
def test_resting_robot_stays_put(face):
    world = World()
    robot = SuperBallRobot(world)
    robot.place_on_face(face)
    start = robot.node_positions()
    robot.set_motor_targets(np.full(12, NORMAL.initial_motor_angle))
    for _ in range(10):
        world.step_for(1.0)
        assert _kinetic_energy(robot) < 1e-6
    assert np.abs(robot.node_positions() - start).max() < 1e-3
    world.close()


@pytest.mark.slow
@pytest.mark.parametrize("params", [NORMAL, HEAVY], ids=["normal", "heavy"])
@pytest.mark.parametrize("face", range(6))
def test_resting_robot_stays_put_60s(face, params):
    world = World()
    robot = SuperBallRobot(world, params)
    robot.place_on_face(face)
    start = robot.node_positions()
    robot.set_motor_targets(np.full(12, params.initial_motor_angle))
    for _ in range(60):
        world.step_for(1.0)
        assert _kinetic_energy(robot) < 1e-6
    assert np.abs(robot.node_positions() - start).max() < 1e-3
    world.close()


def test_robot_is_stable_under_random_commands():
    world = World()
    robot = SuperBallRobot(world)
    robot.place_on_face(2)
    rng = np.random.default_rng(3)
    for _ in range(50):
        robot.set_motor_targets(rng.uniform(NORMAL.motor_min_angle, NORMAL.motor_max_angle, 12))
        world.step_for(0.3)
    robot.set_motor_targets(np.full(12, PULL))
    world.step_for(5.0)
    assert _kinetic_energy(robot) < 1e-3
    assert robot.max_tension_since_reset < 1000.0
    world.close()


def _run_sequence(dt: float) -> np.ndarray:
    """COM displacement (3,) after four flops of a fixed open-loop cable sequence."""
    world = World(physics_dt=dt)
    robot = SuperBallRobot(world, FULL_RANGE)
    robot.place_on_face(0)
    start = robot.com()
    for face in range(4):
        _flop(world, robot, face)
    shift = robot.com() - start
    world.close()
    return shift


def test_halving_the_step_changes_the_result_by_under_5_percent():
    coarse = _run_sequence(DEFAULT_PHYSICS_DT)
    fine = _run_sequence(DEFAULT_PHYSICS_DT / 2)
    assert np.linalg.norm(fine) > 0.8  # the sequence does move the robot
    assert np.linalg.norm(coarse - fine) < 0.05 * np.linalg.norm(fine)


# ---------------------------------------------------------------------- rolling
def test_each_ring_face_tips_onto_the_next_heading_plus_x():
    world = World()
    robot = SuperBallRobot(world, FULL_RANGE)
    for face in range(6):
        robot.place_on_face(face)
        assert _ground_face(robot) == face
        start = robot.com()
        _flop(world, robot, face)
        assert _ground_face(robot) == (face + 1) % 6
        shift = robot.com() - start
        assert 0.5 < shift[0] < 1.0 and abs(shift[1]) < 0.5
    world.close()


def test_chained_flops_roll_along_plus_x():
    world = World()
    robot = SuperBallRobot(world, FULL_RANGE)
    robot.place_on_face(0)
    start = robot.com()
    for k in range(6):
        _flop(world, robot, k)
    assert _ground_face(robot) == 0
    shift = robot.com() - start
    assert shift[0] > 1.2 and abs(shift[1]) < 0.25 * shift[0]  # the zigzag about cancels
    world.close()


# ---------------------------------------------------------------------- equilibria
def test_equilibria_are_cached_symmetric_and_at_rest():
    eqs = [settled_configuration(NORMAL, DEFAULT_PHYSICS_DT, 9.81, f, (7.5,) * 12)
           for f in range(6)]
    again = settled_configuration(NORMAL, DEFAULT_PHYSICS_DT, 9.81, 0, (7.5,) * 12)
    assert again is eqs[0]
    for eq in eqs:
        assert eq.kinetic_energy < 1e-6
        np.testing.assert_allclose(eq.nodes[:, :2].mean(axis=0), 0.0, atol=1e-9)
        # the robot's symmetry maps ring faces onto each other: the same sorted tensions, to
        # 4 N: sticking end caps hold whichever of a range of frictional equilibria they
        # settled into (measured: up to 3.1 N apart)
        np.testing.assert_allclose(np.sort(eq.tensions), np.sort(eqs[0].tensions), atol=4.0)
        assert (eq.tensions > 0).all()  # every cable taut at rest
    assert not eqs[0].nodes.flags.writeable


def test_gravity_scale_compresses_the_settled_robot():
    light = settled_configuration(NORMAL, DEFAULT_PHYSICS_DT, 0.1 * 9.81, 0, (0.0,) * 12)
    heavy = settled_configuration(NORMAL, DEFAULT_PHYSICS_DT, 2.0 * 9.81, 0, (0.0,) * 12)
    assert heavy.nodes[:, 2].mean() < light.nodes[:, 2].mean() - 1e-3
    np.testing.assert_allclose(World(gravity_scale=0.5).gravity, [0, 0, -0.5 * 9.81])


# ---------------------------------------------------------------------- terrain
@pytest.mark.parametrize("terrain", TERRAINS)
def test_ground_height_matches_a_ray_cast(terrain):
    world = World(terrain)
    rng = np.random.default_rng(4)
    for x, y in rng.uniform(-5, 5, (40, 2)):
        hit = pb.rayTest([x, y, 5.0], [x, y, -5.0], physicsClientId=world.client)[0]
        assert hit[0] == world.ground_id
        assert hit[3][2] == pytest.approx(world.ground_height(x, y), abs=1e-6)
    world.close()


def test_terrain_shapes():
    hilly = World("hilly")
    heights = [hilly.ground_height(x, y) for x in np.linspace(-3, 3, 61)
               for y in np.linspace(-3, 3, 61)]
    assert max(heights) - min(heights) == pytest.approx(0.1, abs=0.005)
    up, down = World("uphill"), World("downhill")
    assert up.ground_height(1.0, 3.0) == pytest.approx(np.tan(0.1))
    assert down.ground_height(1.0, -2.0) == pytest.approx(-np.tan(0.1))
    for w in (hilly, up, down):
        w.close()


@pytest.mark.parametrize("terrain", TERRAINS)
def test_ground_normal_is_the_terrain_gradient(terrain):
    world = World(terrain)
    rng = np.random.default_rng(7)
    eps = 0.05  # m: a quarter cell of the hill grid, so the finite difference sees the hill
    for x, y in rng.uniform(-3, 3, (20, 2)):
        gx = (world.ground_height(x + eps, y) - world.ground_height(x - eps, y)) / (2 * eps)
        gy = (world.ground_height(x, y + eps) - world.ground_height(x, y - eps)) / (2 * eps)
        expected = np.array([-gx, -gy, 1.0]) / np.linalg.norm([-gx, -gy, 1.0])
        angle = np.arccos(np.clip(world.ground_normal(x, y) @ expected, -1, 1))
        assert angle < (0.03 if terrain == "hilly" else 1e-6)
    world.close()


@pytest.mark.parametrize("terrain", ["hilly", "uphill", "downhill"])
def test_placing_on_terrain_touches_and_settles(terrain):
    world = World(terrain)
    robot = SuperBallRobot(world)
    robot.place_on_face(4, xy=(0.7, -0.4))
    nodes = robot.node_positions()
    clearance = np.array([nodes[i, 2] - world.ground_height(*nodes[i, :2]) for i in range(12)])
    assert clearance.min() == pytest.approx(NORMAL.rod_radius, abs=3e-3)
    if terrain == "hilly":
        with pytest.raises(ValueError, match="off the hilly terrain"):
            robot.place_on_face(0, xy=(100.0, 0.0))
        robot.place_on_face(4, xy=(0.7, -0.4))
    start = robot.com()
    world.step_for(3.0)
    assert _kinetic_energy(robot) < 1e-3
    assert np.linalg.norm(robot.com() - start) < 0.05
    world.close()


@pytest.mark.parametrize("terrain", ["uphill", "downhill"])
def test_the_gait_on_slopes_stays_on_the_ground(terrain):
    """Regression: under the hand-engineered gait on the slopes a rod end fell through the
    ground after ~5 s and cable tensions reached ~10 kN.  8 s of it: every node's end-cap
    centre stays above the surface (a rod radius at rest), tensions stay near their normal
    peaks (~0.5 kN)."""
    import gymnasium as gym

    from sb3_mdgps.agents.hand_engineered import PunctuatedRollingAgent

    agent = PunctuatedRollingAgent()
    env = gym.make("SuperBall-v0", scenario=terrain, **agent.env_kwargs).unwrapped
    obs, info = env.reset(seed=0, options={"face": 0})
    state, lowest = None, np.inf
    for k in range(80):
        action, state = agent.predict(obs, state, episode_start=np.array([k == 0]))
        obs, _, _, _, info = env.step(action)
        nodes = env.robot.node_positions()
        clearance = nodes[:, 2] - [env.world.ground_height(x, y) for x, y in nodes[:, :2]]
        lowest = min(lowest, float(clearance.min()))
    env.close()
    assert lowest > 0.5 * NORMAL.rod_radius
    assert info["max_tension"] < 1000.0


# ---------------------------------------------------------------------- snapshots
def test_save_restore_is_bit_for_bit():
    world = World("hilly")
    robot = SuperBallRobot(world)
    robot.place_on_face(1)
    rng = np.random.default_rng(5)
    commands = rng.uniform(NORMAL.motor_min_angle, NORMAL.motor_max_angle, (12, 12))
    for theta in commands[:4]:
        robot.set_motor_targets(theta)
        world.step_for(0.3)
    token = world.save_state()

    def continuation():
        states = []
        for theta in commands[4:]:
            robot.set_motor_targets(theta)
            world.step_for(0.3)
            states.append(np.concatenate([robot.state(), robot.rest_lengths,
                                          [robot.max_tension_since_reset, world.time]]))
        return np.array(states)

    first = continuation()
    world.restore_state(token)
    second = continuation()
    world.restore_state(token)
    third = continuation()
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)
    world.discard_state(token)
    world.close()


def _record(world: World, robot: SuperBallRobot, commands: np.ndarray) -> np.ndarray:
    out = []
    for theta in commands:
        robot.set_motor_targets(theta)
        world.step_for(0.2)
        out.append(robot.state())
    return np.array(out)


def test_placement_and_restore_do_not_depend_on_history():
    """Contacts (and their warm starts) from before a placement or a restore are dropped."""
    rng = np.random.default_rng(6)
    before, after = (rng.uniform(NORMAL.motor_min_angle, NORMAL.motor_max_angle, (10, 12))
                     for _ in range(2))
    fresh_world = World()
    fresh = SuperBallRobot(fresh_world)
    fresh.place_on_face(0)
    expected = _record(fresh_world, fresh, after)

    world = World()
    robot = SuperBallRobot(world)
    robot.place_on_face(0)
    token = world.save_state()  # right after a placement: no contacts yet
    world.step_for(1.0)  # at rest on face 0: the contacts a new placement would reuse
    robot.place_on_face(0)
    assert len(pb.getContactPoints(physicsClientId=world.client)) == 0
    np.testing.assert_array_equal(_record(world, robot, after), expected)
    world.restore_state(token)
    assert len(pb.getContactPoints(physicsClientId=world.client)) == 0
    np.testing.assert_array_equal(_record(world, robot, after), expected)
    world.restore_state(token)  # over the contacts of another run
    _record(world, robot, before)
    world.restore_state(token)
    on_face_3 = _record(world, robot, before)
    world.restore_state(token)
    np.testing.assert_array_equal(_record(world, robot, before), on_face_3)
    world.close()
    fresh_world.close()


# ---------------------------------------------------------------------- API
def test_state_and_reads_are_consistent():
    world = World()
    robot = SuperBallRobot(world)
    robot.place_on_face(5)
    x = robot.state()
    assert x.shape == (STATE_DIM,)
    nodes = robot.node_positions()
    np.testing.assert_allclose(x[:36].reshape(12, 3), nodes - nodes.mean(axis=0))
    centres, quats = robot.rod_poses()
    np.testing.assert_allclose(centres, 0.5 * (nodes[g.RODS[:, 0]] + nodes[g.RODS[:, 1]]))
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0)
    rods = np.linalg.norm(nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]], axis=1)
    np.testing.assert_allclose(rods, NORMAL.rod_length)
    np.testing.assert_allclose(robot.motor_angles, NORMAL.initial_motor_angle)
    robot.set_motor_targets(np.full(12, PULL))
    world.step_for(0.5)
    assert robot.kinetic_energy() > 1e-3
    assert robot.kinetic_energy() == pytest.approx(_kinetic_energy(robot), rel=1e-9)
    world.close()


def test_robots_share_a_world():
    world = World()
    a, b = SuperBallRobot(world, FULL_RANGE), SuperBallRobot(world, FULL_RANGE)
    world.add_robot(a)  # idempotent
    assert world.robots == [a, b]
    a.place_on_face(0, xy=(0.0, 0.0))
    b.place_on_face(0, xy=(0.0, 20.0))
    _flop(world, a, 0)  # commands a only ... and b stays put
    assert _ground_face(a) == 1 and _ground_face(b) == 0
    alone = World()
    c = SuperBallRobot(alone, FULL_RANGE)
    c.place_on_face(0)
    _flop(alone, c, 0)
    # the same flop to 3 mm: the contact solver's order differs with two robots, and the
    # friction anchors keep where each contact first stuck (measured 1.5 mm)
    np.testing.assert_allclose(a.node_positions(), c.node_positions(), atol=3e-3)
    world.close()
    alone.close()


def test_bad_input_is_rejected_with_the_value():
    with pytest.raises(ValueError, match="icy"):
        World("icy")
    with pytest.raises(ValueError, match="-1"):
        World(gravity_scale=-1)
    with pytest.raises(ValueError, match="0.05"):
        World(physics_dt=0.05)
    world = World()
    robot = SuperBallRobot(world)
    with pytest.raises(ValueError, match=r"\(3,\)"):
        robot.set_motor_targets(np.zeros(3))
    with pytest.raises(ValueError, match="nan"):
        robot.set_motor_targets(np.full(12, np.nan))
    with pytest.raises(ValueError, match="7"):
        robot.place_on_face(7)
    with pytest.raises(ValueError, match="50"):
        robot.reset_motors(np.full(12, 50.0))
    robot.set_motor_targets(np.full(12, 100.0))  # clipped, not rejected
    np.testing.assert_allclose(robot.motor_targets, NORMAL.motor_max_angle)
    with pytest.raises(ValueError, match="rod_mass|rod_density.*-1"):
        SuperBallRobot(world, NORMAL.replace(rod_density=-1.0))
    with pytest.raises(ValueError, match="motor_min_angle"):
        SuperBallRobot(world, NORMAL.replace(motor_min_angle=50.0))
    world.close()


def test_damped_cables_only_dissipate():
    """Released stretched in free fall, the robot's energy (kinetic + spring) only falls:
    the damping is passive and the integration adds no energy at the default step."""
    world = World(gravity_scale=0.0)
    robot = SuperBallRobot(world)
    robot.set_node_configuration(g.nominal_nodes(NORMAL.rod_length) + [0, 0, 5.0])
    energies = []
    for _ in range(250):
        stretch = np.maximum(robot.cable_lengths() - robot.rest_lengths, 0.0)
        energies.append(_kinetic_energy(robot) + 0.5 * float(_stiffness() @ stretch**2))
        world.step_for(0.02)
    energies = np.array(energies)
    assert energies[-1] < 0.6 * energies[0]
    assert np.diff(energies).max() < 1e-3 * energies[0]
    # what still moves after 5 s is a slow mode the cables barely stretch (so barely damp)
    assert _kinetic_energy(robot) < 2e-3 * energies[0]
    world.close()


def test_an_unstable_face_is_reported():
    """Fully contracted (NTRT's 45 rad) under double gravity the ring face is no stable base:
    placing there says so instead of returning a robot that is not at rest."""
    world = World(gravity_scale=2.0)
    robot = SuperBallRobot(world)
    with pytest.raises(RuntimeError, match="not a stable rest"):
        robot.place_on_face(0, motor_angles=np.full(12, NORMAL.spool_max_angle))
    world.close()


@pytest.mark.slow
def test_crude_flop_gait_matches_the_reference_trial():
    """The reference's crude trial (0.95 m actuated rest lengths, the ground face's cable
    pulled to 0.55 m for 2.5 s then released for 1 s, repeated) covered 3.7 m in 43.5 s on the
    axis-anchored model; with NTRT's surface anchors it covers 9.8 m in 45.5 s, the pace of
    the hand-engineered gait (12.9 m in 60 s)."""
    params = FULL_RANGE.replace(motor_max_angle=45.0)
    world = World()
    robot = SuperBallRobot(world, params)
    robot.place_on_face(0)
    start = robot.com()
    for _ in range(13):  # 45.5 s
        face = _ground_face(robot)
        assert face is not None
        theta = np.zeros(12)
        theta[g.RING_FACES[face][1]] = params.rest_length_to_angle(0.55)
        robot.set_motor_targets(theta)
        world.step_for(2.5)
        robot.set_motor_targets(np.zeros(12))
        world.step_for(1.0)
    shift = robot.com() - start
    assert 8.5 < shift[0] < 11.0 and abs(shift[1]) < 0.3 * shift[0]
    world.close()


@pytest.mark.parametrize("terrain", ["flat", "uphill"])
def test_a_rod_rolling_on_its_side_never_gains_energy(terrain):
    """A lone rod (the robot's rod shape) rolled along the ground: kinetic + potential
    energy only falls.  Bullet's capsule contact alone pumped such a rod from 0.035 to
    0.69 m/s in 20 s on the plane; the end-cap spheres keep the contacts exact."""
    p = NORMAL
    world = World(terrain)
    c = world.client
    inertia_t, inertia_a = rod_inertia(p)
    orn = pb.getQuaternionFromEuler([0.5 * np.pi, 0.0, 0.0])  # axis along y
    rod = pb.createMultiBody(p.rod_mass, rod_collision_shape(p, c),
                             basePosition=[0.0, 0.0, p.rod_radius + 1e-3],
                             baseOrientation=orn, physicsClientId=c)
    pb.changeDynamics(rod, -1, lateralFriction=p.rod_friction, restitution=p.restitution,
                      linearDamping=0.0, angularDamping=0.0,
                      localInertiaDiagonal=[inertia_t, inertia_t, inertia_a],
                      physicsClientId=c)
    world.step_for(0.5)
    speed = 0.3  # m/s along +x (uphill), rolling without slipping
    pb.resetBaseVelocity(rod, [speed, 0.0, 0.0], [0.0, speed / p.rod_radius, 0.0],
                         physicsClientId=c)

    def energy_and_clearance() -> tuple[float, float]:
        (x, y, z), q = pb.getBasePositionAndOrientation(rod, physicsClientId=c)
        v, w = (np.array(a) for a in pb.getBaseVelocity(rod, physicsClientId=c))
        w_local = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3).T @ w
        kinetic = 0.5 * p.rod_mass * v @ v + 0.5 * (
            inertia_t * (w_local[0] ** 2 + w_local[1] ** 2) + inertia_a * w_local[2] ** 2)
        normal_z = world.ground_normal(x, y)[2]
        clearance = (z - world.ground_height(x, y)) * normal_z
        return kinetic + p.rod_mass * 9.81 * z, clearance

    e0, _ = energy_and_clearance()
    kinetic0 = 0.5 * p.rod_mass * speed**2 + 0.5 * inertia_a * (speed / p.rod_radius) ** 2
    for _ in range(100):
        world.step_for(0.1)
        energy, clearance = energy_and_clearance()
        assert energy - e0 < 0.02 * kinetic0
        assert clearance > p.rod_radius - 2e-3  # not sunk into the ground
    world.close()


def _replay(env: gym.Env, actions_file: str) -> tuple[dict, float, float]:
    """Step the reset ``env`` through the recorded commands in ``data/actions_file`` and close
    it; return the last info, the lowest rod end's height above the terrain (m) and the
    fastest centre-of-mass speed between control steps (m/s)."""
    actions = np.load(Path(__file__).parent / "data" / actions_file)
    robot, world = env.unwrapped.robot, env.unwrapped.world
    lowest, fastest, com = np.inf, 0.0, None
    for action in actions:
        _, _, _, _, info = env.step(action)
        clearance = [n[2] - world.ground_height(n[0], n[1]) for n in robot.node_positions()]
        lowest = min(lowest, min(clearance))
        if com is not None:
            fastest = max(fastest, float(np.linalg.norm(info["com"] - com)) / CONTROL_DT)
        com = info["com"]
    env.close()
    return info, lowest, fastest


def test_a_fast_learned_gait_keeps_the_robot_whole():
    """Replays, open loop from face 3, the commands of a learned MDGPS gait that rolls fast
    with its rods spinning on their end caps.  At a 10 ms step this sequence drove an end cap
    17 cm into the ground after 39 s and tore the robot apart (5.5 kN); the default step must
    keep every end cap on the ground and the tensions near the motors' cap."""
    env = gym.make("SuperBall-v0", observation_mode="state", scenario="noise_0",
                   safe_actions=False)
    env.reset(options={"face": 3})
    info, lowest, _ = _replay(env, "rolling_spin_actions.npy")
    assert info["max_tension"] < 600.0
    assert lowest > NORMAL.rod_radius - 0.015  # end caps sink at most 1.5 cm
    assert info["distance"] > 2.0  # and it still rolls


def test_a_policy_tumbling_down_the_slope_keeps_the_robot_whole():
    """Replays, open loop from face 2 uphill, the commands of a learned SAC policy that
    tumbles the robot backwards down the slope, its rods spinning up on their end caps.
    With the rods' spin free this sequence sank an end cap 51 cm into the ground and threw
    the robot off at 7.7 m/s (1.9 kN); with the spin damping every end cap stays on the
    ground, the tensions near the motors' cap and the speed a tumble's."""
    env = gym.make("SuperBall-v0", observation_mode="state", scenario="uphill")
    env.reset(seed=0, options={"face": 2})
    info, lowest, fastest = _replay(env, "uphill_tumble_actions.npy")
    assert info["max_tension"] < 600.0
    assert lowest > NORMAL.rod_radius - 0.015  # end caps sink at most 1.5 cm
    assert fastest < 2.0  # m/s
    # (recorded on the axis-anchored robot, where it tumbled 2+ m down the slope; on the
    # surface-anchored one the same commands move it 1.3 m down)
    assert info["distance"] < -1.0
