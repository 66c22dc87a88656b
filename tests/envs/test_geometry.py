"""Topology and nominal shape of SUPERball against the reference's facts."""

import itertools

import numpy as np
import pytest

from envs.superball import geometry as g
from envs.superball.params import HEAVY, NORMAL

L = NORMAL.rod_length


def _cable_set(cables):
    return {frozenset(map(int, c)) for c in cables}


def test_counts_and_each_node_once_per_rod():
    assert g.RODS.shape == (6, 2) and g.CABLES.shape == (24, 2)
    assert sorted(g.RODS.ravel().tolist()) == list(range(12))
    # every node anchors exactly one motor and four cables
    assert sorted(g.ACTUATED_CABLES[:, 0].tolist()) == list(range(12))
    degree = np.bincount(g.CABLES.ravel(), minlength=12)
    assert (degree == 4).all()
    assert len(_cable_set(g.CABLES)) == 24


def test_nominal_shape():
    nodes = g.nominal_nodes(L)
    np.testing.assert_allclose(nodes.mean(axis=0), 0.0, atol=1e-12)
    rods = np.linalg.norm(nodes[g.RODS[:, 0]] - nodes[g.RODS[:, 1]], axis=1)
    np.testing.assert_allclose(rods, L)
    cables = np.linalg.norm(nodes[g.CABLES[:, 0]] - nodes[g.CABLES[:, 1]], axis=1)
    np.testing.assert_allclose(cables, np.sqrt(6) / 4 * L)


def test_closed_triangles_and_ring_faces():
    cables = _cable_set(g.CABLES)
    actuated = _cable_set(g.ACTUATED_CABLES)
    closed = [
        tri for tri in itertools.combinations(range(12), 3)
        if all(frozenset(e) in cables for e in itertools.combinations(tri, 2))
    ]
    assert len(closed) == 8
    ring = {frozenset(nodes) for nodes, _ in g.RING_FACES}
    full = {frozenset(f) for f in g.FULLY_ACTUATED_FACES}
    assert ring | full == {frozenset(t) for t in closed} and not ring & full
    for nodes, motor in g.RING_FACES:
        edges = [frozenset(e) for e in itertools.combinations(nodes, 2)]
        act = [e for e in edges if e in actuated]
        assert act == [frozenset(map(int, g.ACTUATED_CABLES[motor]))]
    for face in g.FULLY_ACTUATED_FACES:
        assert all(frozenset(e) in actuated for e in itertools.combinations(face, 2))


def test_params_units_and_variants():
    assert NORMAL.rod_mass == pytest.approx(2.59, abs=0.01)
    assert NORMAL.motor_speed == pytest.approx(0.2 / 0.009)
    assert NORMAL.min_rest_length == pytest.approx(0.95 - 0.009 * 40)
    assert NORMAL.max_rest_length == pytest.approx(0.95 - 0.009 * 7.5)
    theta = np.array([7.5, 20.0, 40.0])
    rest = NORMAL.angle_to_rest_length(theta)
    np.testing.assert_allclose(NORMAL.rest_length_to_angle(rest), theta)
    assert HEAVY.rod_mass > NORMAL.rod_mass and HEAVY.cable_speed < NORMAL.cable_speed


def test_action_mapping_round_trip_and_direction():
    from envs.superball.actions import (
        action_to_motor_angles,
        action_to_rest_lengths,
        motor_angles_to_action,
    )

    a = np.linspace(-1, 1, 12)
    np.testing.assert_allclose(motor_angles_to_action(action_to_motor_angles(a, NORMAL), NORMAL), a)
    rest = action_to_rest_lengths(np.array([-1.0, 1.0]), NORMAL)
    assert rest[0] == pytest.approx(NORMAL.max_rest_length)
    assert rest[1] == pytest.approx(NORMAL.min_rest_length)
