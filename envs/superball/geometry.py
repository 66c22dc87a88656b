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
