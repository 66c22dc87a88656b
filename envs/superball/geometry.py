"""SUPERball topology: node numbering, rods, cables and ground faces.

Everything here is pure topology and the nominal (unstressed, icosahedral) shape.
Indices are 0-based in code; the reference (NTRT ``T6Model``) numbers nodes 1..12,
so node ``i`` here is NTRT node ``i + 1``.

Frames: NTRT is y-up; PyBullet and this package are z-up.  The conversion is the
proper rotation (x, y, z)_ntrt -> (x, -z, y), applied once in :func:`nominal_nodes`.
"""

from __future__ import annotations

import numpy as np

N_NODES = 12
N_RODS = 6
N_ACTUATED = 12
N_PASSIVE = 12
N_CABLES = N_ACTUATED + N_PASSIVE


def _zero_based(pairs: list[tuple[int, int]]) -> np.ndarray:
    return np.asarray(pairs, dtype=np.int64) - 1


#: Rod end pairs (NTRT 1-2, 3-4, ...). Row r holds the two nodes of rod r.
RODS: np.ndarray = _zero_based([(1, 2), (3, 4), (5, 6), (7, 8), (9, 10), (11, 12)])

#: Actuated cables: motor i sits on node i and pulls cable i -> j (row i = motor i).
ACTUATED_CABLES: np.ndarray = _zero_based(
    [(1, 11), (2, 5), (3, 7), (4, 2), (5, 9), (6, 3),
     (7, 6), (8, 12), (9, 8), (10, 1), (11, 10), (12, 4)]
)

#: Passive cables (fixed rest length).
PASSIVE_CABLES: np.ndarray = _zero_based(
    [(1, 9), (1, 5), (11, 2), (11, 4), (10, 12), (10, 8),
     (3, 5), (3, 2), (7, 4), (7, 12), (6, 8), (6, 9)]
)

#: All 24 cables, actuated first (cable c < 12 is driven by motor c).
CABLES: np.ndarray = np.concatenate([ACTUATED_CABLES, PASSIVE_CABLES], axis=0)

#: The six "ring" faces, each a closed cable triangle with exactly one actuated edge,
#: listed in the order the robot rolls through them (shortening the face's motor tips
#: it onto the next face; verified in simulation, see the env tests).
#: Each entry: (three nodes, index of the motor whose cable is the face's actuated edge).
RING_FACES: tuple[tuple[tuple[int, int, int], int], ...] = tuple(
    (tuple(n - 1 for n in nodes), motor - 1)  # type: ignore[misc]
    for nodes, motor in [
        ((1, 5, 9), 5),
        ((6, 8, 9), 9),
        ((8, 10, 12), 8),
        ((4, 7, 12), 12),
        ((2, 4, 11), 4),
        ((2, 3, 5), 2),
    ]
)

#: The two closed faces whose three edges are all actuated (not used as start states).
FULLY_ACTUATED_FACES: tuple[tuple[int, int, int], ...] = ((0, 9, 10), (2, 5, 6))


def nominal_nodes(rod_length: float) -> np.ndarray:
    """Node positions (12, 3) of the nominal icosahedron, z-up, centred on the origin.

    With s = L/4 and h = L/2 (reference table, y-up), parallel rods lie L/2 apart and
    every cable has the nominal length sqrt(6)/4 * L.
    """
    s, h = rod_length / 4.0, rod_length / 2.0
    ntrt = np.array(
        [
            (s, 0, h), (s, 0, -h), (0, h, -s), (0, -h, -s), (h, s, 0), (-h, s, 0),
            (-s, 0, -h), (-s, 0, h), (0, h, s), (0, -h, s), (h, -s, 0), (-h, -s, 0),
        ],
        dtype=np.float64,
    )
    return np.stack([ntrt[:, 0], -ntrt[:, 2], ntrt[:, 1]], axis=1)


def node_to_rod() -> tuple[np.ndarray, np.ndarray]:
    """For each node: the rod it belongs to and which end (0 or 1) it is."""
    rod = np.empty(N_NODES, dtype=np.int64)
    end = np.empty(N_NODES, dtype=np.int64)
    for r, (a, b) in enumerate(RODS):
        rod[a], end[a] = r, 0
        rod[b], end[b] = r, 1
    return rod, end


def anchor_points(rod_length: float, rod_radius: float) -> np.ndarray:
    """Where each cable attaches, (24, 2, 3): cable ``c``'s first and second end, in the
    nominal shape of :func:`nominal_nodes`.

    NTRT (``tgRodInfo::getConnectionPoint``) attaches a cable not on the rod's axis but on its
    surface: at the end node plus ``rod_radius`` along the direction perpendicular to the rod
    that points towards the cable's other node.  NTRT computes this once, in the built shape,
    and the point then moves with the rod; so do we (see :func:`anchor_offsets`).
    """
    nodes = nominal_nodes(rod_length)
    rod, end = node_to_rod()
    axes = nodes[RODS[:, 1]] - nodes[RODS[:, 0]]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    out = np.empty((N_CABLES, 2, 3))
    for k in range(2):
        here, there = CABLES[:, k], CABLES[:, 1 - k]
        d = nodes[there] - nodes[here]
        a = axes[rod[here]]
        perp = d - (d * a).sum(axis=1, keepdims=True) * a
        perp /= np.linalg.norm(perp, axis=1, keepdims=True)
        out[:, k] = nodes[here] + rod_radius * perp
    return out


def nominal_anchor_lengths(rod_length: float, rod_radius: float) -> np.ndarray:
    """Anchor-to-anchor length (24,) m of every cable in the nominal shape."""
    a = anchor_points(rod_length, rod_radius)
    return np.linalg.norm(a[:, 1] - a[:, 0], axis=1)


def quaternion_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) rotating unit vector ``u`` onto unit vector ``v``."""
    w = 1.0 + float(u @ v)
    if w < 1e-12:  # opposite vectors: rotate by pi about any axis normal to u
        axis = np.cross(u, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(u, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([*axis, 0.0])
    q = np.array([*np.cross(u, v), w])
    return q / np.linalg.norm(q)


def rod_poses_from_nodes(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rod centres (6, 3) and quaternions (6, 4) whose local z runs from end 0 to end 1.

    Nodes fix a rod's axis but not its spin about it; this takes the shortest rotation from
    the world z axis, which is the rods' built frame in :func:`nominal_nodes` and so the
    frame the cable anchors of :func:`anchor_offsets` are fixed in.
    """
    ends0, ends1 = nodes[RODS[:, 0]], nodes[RODS[:, 1]]
    axes = ends1 - ends0
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    ez = np.array([0.0, 0.0, 1.0])
    quats = np.array([quaternion_between(ez, a) for a in axes])
    return 0.5 * (ends0 + ends1), quats


def quaternion_matrices(quats: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in (x, y, z, w) order."""
    x, y, z, w = np.moveaxis(np.asarray(quats, dtype=np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def anchor_offsets(rod_length: float, rod_radius: float) -> np.ndarray:
    """Cable anchors in their rods' body frames, (24, 2, 3) m: cable ``c``'s end ``k`` sits at
    ``centre + R @ offsets[c, k]`` on the rod of node ``CABLES[c, k]`` (rod frame as in
    :func:`rod_poses_from_nodes`; the anchors of :func:`anchor_points`)."""
    nodes = nominal_nodes(rod_length)
    centres, quats = rod_poses_from_nodes(nodes)
    rot = quaternion_matrices(quats)
    rod, _ = node_to_rod()
    end_rod = rod[CABLES]  # (24, 2)
    world = anchor_points(rod_length, rod_radius) - centres[end_rod]
    return np.einsum("ckji,ckj->cki", rot[end_rod], world)
